"""Tests of sdp_ros.evaluation.saliency_tuning (leave-one-dataset-out selection and its
per-dataset table)."""
from __future__ import annotations

from dataclasses import replace
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sdp_ros.algorithms.bd_saliency import BdConfig, compute_saliency
from sdp_ros.data.frames import FramesError
from sdp_ros.evaluation import saliency_tuning as st
from sdp_ros.evaluation.saliency_metrics import aggregate_scores, evaluate_image

GRID = {'seg_k': (100.0, 200.0), 'fg_weight': (0.0, 0.8)}


def make_set(seed: int, n: int = 3, h: int = 60, w: int = 80) -> list[st.TuneFrame]:
    """Tabletop-like frames: a tilted plane with two boxes, one protruding, one flat."""
    rng = np.random.default_rng(seed)
    out = []
    yy, xx = np.mgrid[:h, :w]
    for i in range(n):
        img = np.clip(120 + rng.normal(0, 5, (h, w, 3)), 0, 255).astype(np.uint8)
        depth = (1.0 / (0.4 + 0.01 * yy + 0.002 * xx)).astype(np.float32)
        y0, x0 = int(rng.integers(10, 30)), int(rng.integers(10, 50))
        obj = np.zeros((h, w), bool)
        obj[y0:y0 + 15, x0:x0 + 15] = True
        img[obj] = (40 + 20 * i, 60, 200)
        depth[obj] *= 0.8
        img[2:10, 2:30] = (30, 200, 30)  # a flat, distinctive patch: not salient
        depth[::7, ::5] = np.nan  # holes
        out.append(st.TuneFrame(f'{seed}_{i}', img, depth, obj))
    return out


@pytest.fixture(scope='module')
def sets() -> dict[str, list[st.TuneFrame]]:
    return {'a': make_set(0), 'b': make_set(1)}


def test_region_level_evaluation_equals_the_model(sets: dict[str, list[st.TuneFrame]]) -> None:
    """The tuner's cached, region-level path scores exactly what compute_saliency produces."""
    tuner = st.Tuner(sets)
    params = {'seg_k': 100.0, 'fg_weight': 0.8, 'fg_bd_gate': 0.25}
    for refine in (0.0, 0.03):
        got = tuner.evaluate({**params, 'refine_radius_frac': refine})
        cfg = BdConfig(**params, refine_radius_frac=refine)
        for s, frames in sets.items():
            want = aggregate_scores([evaluate_image(
                compute_saliency(f.color_bgr, f.depth, cfg).saliency, f.salient)
                for f in frames])
            for k in ('f_adaptive', 'f_max', 'mae'):
                assert got[s][k] == pytest.approx(want[k], abs=1e-9), (s, k, refine)
    paper = tuner.evaluate(dict(st.DEPARTURES['paper model (BdConfig.paper())']))
    want = aggregate_scores([evaluate_image(
        compute_saliency(f.color_bgr, f.depth, BdConfig.paper()).saliency, f.salient)
        for f in sets['a']])
    assert paper['a']['mae'] == pytest.approx(want['mae'], abs=1e-9)


def fake_rows(prefs: dict[str, float], values: tuple[float, ...] = (1.0, 2.0, 3.0)
              ) -> list[tuple[dict[str, Any], dict[str, dict[str, float]]]]:
    """Grid rows of a fake objective: set ``s`` scores ``1 - |x - prefs[s]|`` (F), MAE 0."""
    return [({'x': v}, {s: {'f_adaptive': 1.0 - abs(v - p), 'f_max': 0.0, 'mae': 0.0}
                        for s, p in prefs.items()}) for v in values]


def test_lodo_never_scores_a_value_on_the_set_it_was_chosen_on() -> None:
    # each set prefers a different value; a and b agree against c
    rows = fake_rows({'a': 1.0, 'b': 1.0, 'c': 3.0, 'c_stereo': 3.0, 'other': 2.0})
    assert st.choose(rows, ['a', 'b', 'c']) == {'x': 1.0}
    folds = st.lodo(rows, ['a', 'b', 'c'], ['c_stereo', 'other'])
    assert folds['a'] == {'params': {'x': 1.0}, 'chosen_on': ['b', 'c'], 'held_out': True}
    assert folds['b']['params'] == {'x': 1.0} and folds['b']['chosen_on'] == ['a', 'c']
    # c alone prefers 3; held out it gets what a and b chose, never its own preference
    assert folds['c']['params'] == {'x': 1.0} and folds['c']['chosen_on'] == ['a', 'b']
    # a report-only copy of c is scored with the choice that did not see c
    assert folds['c_stereo']['chosen_on'] == ['a', 'b'] and folds['c_stereo']['held_out']
    # a report-only set without a source: the choice on all selection sets
    assert folds['other']['chosen_on'] == ['a', 'b', 'c']
    for name, fold in folds.items():
        assert name not in fold['chosen_on']
    # three sets, three preferences: each held-out choice is the others' compromise
    rows3 = fake_rows({'a': 1.0, 'b': 2.0, 'c': 3.0}, (1.0, 1.5, 2.0, 2.5, 3.0))
    f3 = st.lodo(rows3, ['a', 'b', 'c'])
    assert [f3[s]['params']['x'] for s in 'abc'] == [2.0, 1.0, 1.0]  # first of equals
    assert st.choose(rows3, ['b', 'c']) == {'x': 2.0}
    # one selection set: nothing to hold out, and the row says so
    one = st.lodo(rows, ['a'], ['a_8bit'])
    assert one['a'] == {'params': {'x': 1.0}, 'chosen_on': ['a'], 'held_out': False}
    assert one['a_8bit']['held_out'] is False
    with pytest.raises(ValueError):
        st.choose(rows, [])


def test_source_of_is_the_longest_prefix() -> None:
    sel = ['mosd_dev', 'mosd_clutter_dev', 'rgbd_sod_dev']
    assert st.source_of('mosd_clutter_dev_stereo', sel) == 'mosd_clutter_dev'
    assert st.source_of('mosd_dev_stereo_8bit', sel) == 'mosd_dev'
    assert st.source_of('desk', sel) is None


def test_tune_rows_are_held_out_and_report_sets_never_choose(
        sets: dict[str, list[st.TuneFrame]]) -> None:
    report = {'a_8bit': [replace(f, depth=st.requantise_8bit(f.depth)) for f in sets['a']]}
    res = st.tune(sets, GRID, report, with_baselines=False)
    tuner = st.Tuner({**sets, **report})
    rows = tuner.search(GRID)
    best = max(rows, key=lambda r: st.objective(r[1], ['a', 'b']))
    assert res['selected']['params'] == best[0]
    assert res['selected']['J'] == pytest.approx(
        st.objective(res['selected']['per_set'], ['a', 'b']), abs=1e-3)
    assert set(res['rows']) == {'a', 'b', 'a_8bit'}
    for held, other in (('a', 'b'), ('b', 'a'), ('a_8bit', 'b')):
        row = res['rows'][held]
        assert row['chosen_on'] == [other] and row['held_out']
        best_other = max(rows, key=lambda r: st.objective(r[1], [other]))
        assert row['params'] == best_other[0]
        want = tuner.evaluate(row['params'], [held])[held]
        assert row['default']['mae'] == pytest.approx(want['mae'], abs=1e-4)
        paper = tuner.evaluate({**row['params'], **st.MODEL_ROWS['paper']}, [held])[held]
        assert row['paper']['f_adaptive'] == pytest.approx(paper['f_adaptive'], abs=1e-4)
        assert row['never_worse'] == (row['default']['f_adaptive'] >= row['paper']['f_adaptive']
                                      and row['default']['mae'] <= row['paper']['mae'])
    assert all(r['untrusted_frames'] == [] for r in res['rows'].values())  # clean depth
    # the report set changes nothing chosen
    assert st.tune(sets, GRID, with_baselines=False)['selected'] == res['selected']
    # the depth foreground helps on these frames (the flat patch fools colour contrast)
    assert res['profiles']['fg_weight']['0.8'] > res['profiles']['fg_weight']['0.0']
    assert set(res['departures']) == set(st.DEPARTURES)
    assert res['report_sets'] == {'a_8bit': 3}


def far_dotted(frame: st.TuneFrame, seed: int = 0) -> st.TuneFrame:
    """The frame with its depth holes filled and far, noisy dots closer than the opening's
    disc: depth the trust check must reject."""
    rng = np.random.default_rng(seed)
    assert frame.depth is not None
    d = np.where(np.isfinite(frame.depth), frame.depth, 2.0).astype(np.float32)
    d[1::6, 1::6] = 20.0 + rng.uniform(0, 1, d[1::6, 1::6].shape)
    return replace(frame, depth=d)


def test_rows_list_the_frames_whose_depth_is_untrusted(
        sets: dict[str, list[st.TuneFrame]]) -> None:
    report = {'b_bad': [far_dotted(f) for f in sets['b']]}
    res = st.tune(sets, {'fg_weight': (0.8,)}, report, with_baselines=False)
    row = res['rows']['b_bad']
    assert row['untrusted_frames'] == [f.name for f in sets['b']]
    # untrusted everywhere: the default row is the colour-only row
    assert row['default']['mae'] == pytest.approx(row['colour_only']['mae'], abs=1e-9)
    assert row['no_trust']['mae'] != pytest.approx(row['default']['mae'], abs=1e-3)
    assert res['rows']['b']['untrusted_frames'] == []


def test_tune_scores_the_baselines_and_flags_a_loss(sets: dict[str, list[st.TuneFrame]]
                                                    ) -> None:
    small = {'a': sets['a'][:1], 'b': sets['b'][:1]}
    res = st.tune(small, {'fg_weight': (0.0,), 'fg_bd_gate': (0.0,)})
    row = res['rows']['a']
    assert set(st.BASELINES) <= set(row)
    f = small['a'][0]
    want = evaluate_image(st.BASELINES['centre'](f.color_bgr), f.salient)
    assert row['centre']['mae'] == pytest.approx(want.mae, abs=1e-4)
    assert row['never_worse'] == all(
        row['default']['f_adaptive'] >= row[r]['f_adaptive']
        and row['default']['mae'] <= row[r]['mae'] for r in ('paper', 'centre'))
    # the grid's only point switches depth off: the default row is the colour-only row
    assert row['params'] == {'fg_weight': 0.0, 'fg_bd_gate': 0.0}
    assert row['colour_only']['mae'] == pytest.approx(row['default']['mae'], abs=1e-4)


def test_requantise_8bit_is_the_salient_object_format() -> None:
    d = np.array([[1.0, 2.0], [np.nan, 3.0]], np.float32)
    q = st.requantise_8bit(d)
    assert q is not None
    np.testing.assert_allclose(q, np.array([[1, 128], [256, 255]]) / 256.0)
    assert st.requantise_8bit(None) is None


def test_main_writes_json_and_reports_bad_input(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str],
                                                sets: dict[str, list[st.TuneFrame]]) -> None:
    def loader(folders: Any, limit: Any) -> dict[str, list[st.TuneFrame]]:
        return {str(folders[0]): sets['a'][:2]}

    rc = st.main(['--frames', 'a', '--report', 'a_stereo', '--requantise', '--grid', 'quick',
                  '--no-baselines', '--json', '--out', str(tmp_path)], loader)
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out['grid_name'] == 'quick' and out['grid'] == {'fg_weight': [0.0, 0.9]}
    # the frames have NaN holes: both sets get an 8-bit copy, reported only
    assert set(out['rows']) == {'a', 'a_stereo', 'a_8bit', 'a_stereo_8bit'}
    assert out['sets'] == {'a': 2} and set(out['report_sets']) == {'a_stereo', 'a_8bit',
                                                                   'a_stereo_8bit'}
    assert 'centre' not in out['rows']['a']
    assert json.loads((tmp_path / 'saliency_tuning.json').read_text())['sets'] == {'a': 2}

    def bad(folders: Any, limit: Any) -> dict[str, list[st.TuneFrame]]:
        raise FramesError('nothing here')

    assert st.main(['--frames', 'x'], bad) == 2
    assert 'nothing here' in capsys.readouterr().err

    def bad_report(folders: Any, limit: Any) -> dict[str, list[st.TuneFrame]]:
        if str(folders[0]) == 'x':
            raise FramesError('no report frames')
        return {'a': sets['a'][:1]}

    assert st.main(['--frames', 'a', '--report', 'x'], bad_report) == 2
    assert 'no report frames' in capsys.readouterr().err
    with pytest.raises(ValueError):
        st.tune({}, GRID)

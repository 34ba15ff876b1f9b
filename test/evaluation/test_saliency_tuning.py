"""Tests of sdp_ros.evaluation.saliency_tuning (grid search with leave-one-set-out checks)."""
from __future__ import annotations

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
REFINE = {'refine_radius_frac': (0.0, 0.03)}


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


def test_tune_selection_and_leave_one_set_out(sets: dict[str, list[st.TuneFrame]]) -> None:
    res = st.tune(sets, GRID, REFINE)
    sel = res['selected']
    assert set(sel['params']) == set(GRID) | set(REFINE)
    assert sel['J'] == pytest.approx(st.objective(sel['per_set'], ['a', 'b']), abs=1e-3)
    # the choice is the argmax of J over the grid (stage 1), then over the refinement
    tuner = st.Tuner(sets)
    rows = tuner.search(GRID)
    best = max(rows, key=lambda r: st.objective(r[1], ['a', 'b']))
    assert {k: sel['params'][k] for k in GRID} == best[0]
    # held out: chosen on the other set only, scored on this one
    assert set(res['loso']) == {'a', 'b'}
    for held, other in (('a', 'b'), ('b', 'a')):
        fold = res['loso'][held]
        assert fold['chosen_on'] == [other]
        best_other = max(rows, key=lambda r: st.objective(r[1], [other]))
        assert {k: fold['params'][k] for k in GRID} == best_other[0]
        want = tuner.evaluate(fold['params'], [held])[held]
        assert fold['held_out']['mae'] == pytest.approx(want['mae'], abs=1e-4)
    # the depth foreground helps on these frames (the flat patch fools colour contrast)
    assert res['profiles']['fg_weight']['0.8'] > res['profiles']['fg_weight']['0.0']
    assert [r['params'] for r in res['stage2']] == [{'refine_radius_frac': v}
                                                    for v in REFINE['refine_radius_frac']]
    assert set(res['departures']) == set(st.DEPARTURES)
    assert set(res['paper']) == {'a', 'b'}


def test_main_writes_json_and_reports_bad_input(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str],
                                                sets: dict[str, list[st.TuneFrame]]) -> None:
    def loader(folders: Any, limit: Any) -> dict[str, list[st.TuneFrame]]:
        return {'a': sets['a'][:2]}

    rc = st.main(['--frames', 'x', '--grid', 'quick', '--json', '--out', str(tmp_path)], loader)
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out['grid_name'] == 'quick' and out['loso'] == {}
    assert json.loads((tmp_path / 'saliency_tuning.json').read_text())['sets'] == {'a': 2}

    def bad(folders: Any, limit: Any) -> dict[str, list[st.TuneFrame]]:
        raise FramesError('nothing here')

    assert st.main(['--frames', 'x'], bad) == 2
    assert 'nothing here' in capsys.readouterr().err
    with pytest.raises(ValueError):
        st.tune({}, GRID, REFINE)

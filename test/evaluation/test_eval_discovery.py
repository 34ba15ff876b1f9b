"""``sdp-evaluate discovery``: contract, metric plumbing, late fusion vs M1 / M2, mOSD run."""
from __future__ import annotations

import argparse
import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

from sdp_ros.data.frames import EvalFrame, FramesError
from sdp_ros.evaluation import cli as evaluate
from sdp_ros.evaluation import discovery as ed
from sdp_ros.evaluation.discovery_metrics import precision_recall_at

MOSD = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'mosd_dev'
KEYS = ('1', '5', '10', '20', '50')


def _run(argv: list[str]) -> tuple[int, dict]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = evaluate.main(argv)
    lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
    assert len(lines) == 1  # exactly one JSON object on stdout
    return rc, json.loads(lines[0])


@pytest.fixture(scope='module')
def desk_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small generated Bumblebee-style desk bag (2 frames per sequence, 256x192)."""
    from sdp_ros.data import bag_gen
    out = tmp_path_factory.mktemp('eval_disc') / 'desk_small'
    return bag_gen.make_desk_bag(out, n_frames=2, width=256, height=192, progress=False)


@pytest.fixture(scope='module')
def desk_result(desk_bag: Path, tmp_path_factory: pytest.TempPathFactory
                ) -> tuple[int, dict, Path]:
    out = tmp_path_factory.mktemp('eval_disc_out')
    rc, res = _run(['discovery', '--bag', str(desk_bag), '--json', '--out', str(out)])
    return rc, res, out


def _check_block(d: dict) -> None:
    for group in ('recall_at', 'precision_at'):
        assert tuple(d[group]) == KEYS
        assert all(0.0 <= v <= 1.0 for v in d[group].values())
    assert 0.0 <= d['auc'] <= 1.0
    rec = [d['recall_at'][k] for k in KEYS]
    assert rec == sorted(rec)  # recall never drops with more candidates


def test_command_on_generated_bag_returns_contract(desk_result) -> None:
    rc, res, out = desk_result
    assert rc == 0
    assert res['frames'] == 6 and res['objects'] > 0 and res['split'] == 'all'
    assert set(res['methods']) == {'M1', 'M2', 'M3', 'M4'}
    assert set(res['rankings']) == {'R1', 'R2', 'R3'}
    for group in ('methods', 'rankings'):
        for d in res[group].values():
            _check_block(d)
            _check_block(d['mask'])
            assert 'curve_recall' not in d  # curves only in the --out file
            assert 0 < d['mean_candidates'] <= 50
    assert res['methods']['M4']['config'] == 'M4+R3'
    assert res['rankings']['R1']['config'] == 'M4+R1'
    # R3 with M4 is the same configuration in both groups
    assert res['rankings']['R3']['recall_at'] == res['methods']['M4']['recall_at']
    # a bag is a sequence: objects discovered over time, cumulative and bounded
    ot = res['over_time']
    assert ot['objects_total'] >= 6  # the desk layout's objects (+ the hand)
    for d in ot['methods'].values():
        assert len(d['discovered']) == 6 and d['discovered'] == sorted(d['discovered'])
        assert d['discovered'][-1] <= ot['objects_total']
    assert ot['methods']['M4']['discovered'][-1] >= 4
    # --out: JSON, curves and the plot
    assert json.loads((out / 'discovery.json').read_text())['frames'] == 6
    curves = json.loads((out / 'discovery_curves.json').read_text())
    for group in ('methods', 'rankings'):
        for name, d in curves[group].items():
            assert len(d['recall']) == len(d['precision']) == 50
            assert d['recall'][9] == pytest.approx(res[group][name]['recall_at']['10'],
                                                   abs=1e-4)
    png = out / 'discovery_recall.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size < 300_000


def test_late_fusion_recalls_at_least_m1_and_m2_on_desk(desk_result) -> None:
    """Measured on this 6-frame bag (box IoU): recall@50 M1 0.57, M2 0.00, M4 0.57; mask IoU
    the same. (On the committed 24-frame 1024x768 desk bag it does NOT hold: M4 0.85 vs
    M1 0.87, see docs/results/discovery.md.)"""
    _, res, _ = desk_result
    m = res['methods']
    for crit in ('box', 'mask'):
        get = (lambda d: d['recall_at']['50']) if crit == 'box' else \
            (lambda d: d['mask']['recall_at']['50'])
        assert get(m['M4']) >= get(m['M1']), crit
        assert get(m['M4']) >= get(m['M2']), crit
    assert m['M4']['recall_at']['50'] >= 0.45
    assert m['M4']['auc'] >= 0.4
    # R3 ranks better than R1 on these scenes (AUC 0.51 vs 0.44 measured)
    assert res['rankings']['R3']['auc'] > res['rankings']['R1']['auc']


def test_late_fusion_pool_recalls_at_least_m1_and_m2(desk_bag: Path,
                                                    tmp_path_factory: pytest.TempPathFactory
                                                    ) -> None:
    """With every candidate kept (no top-n budget), late fusion M4 pools M1's and M2's
    candidates, so it must recall at least as much as either (near-duplicates removed keep a
    better-ranked twin). Measured on the committed desk bag: M4 0.954, M1 0.927, M2 0.576;
    on mOSD odd frames: M4 1.00, M1 1.00, M2 0.93 (docs/results/discovery.md)."""
    out = tmp_path_factory.mktemp('eval_disc_pool')
    rc, res = _run(['discovery', '--bag', str(desk_bag), '--methods', 'M1', 'M2', 'M4',
                    '--rankings', '--max-n', '400', '--json', '--out', str(out)])
    assert rc == 0
    curves = json.loads((out / 'discovery_curves.json').read_text())['methods']
    pool = {m: curves[m]['recall'][-1] for m in ('M1', 'M2', 'M4')}
    assert max(res['methods'][m]['mean_candidates'] for m in pool) < 400  # nothing cut off
    assert pool['M4'] >= pool['M1'] and pool['M4'] >= pool['M2'], pool
    assert pool['M4'] > 0.5, pool


# --------------------------------------------------------------------------- pieces


def test_pooled_curves_equal_precision_recall_at() -> None:
    rng = np.random.default_rng(5)
    cands, gts = [], []
    for _ in range(4):
        g = []
        for _ in range(int(rng.integers(1, 4))):
            m = np.zeros((40, 50), bool)
            y, x = rng.integers(0, 30), rng.integers(0, 40)
            m[y:y + int(rng.integers(4, 10)), x:x + int(rng.integers(4, 10))] = True
            g.append(m)
        c = []
        for _ in range(int(rng.integers(0, 12))):
            m = np.roll(g[int(rng.integers(len(g)))], tuple(rng.integers(-3, 4, 2)), (0, 1))
            c.append(m)
        cands.append(c)
        gts.append(g)
    from sdp_ros.evaluation.discovery_metrics import box_iou_matrix, mask_iou_matrix

    def box(m: np.ndarray) -> tuple[int, int, int, int]:
        ys, xs = np.nonzero(m)
        return (xs.min(), ys.min(), xs.max(), ys.max())

    n_gt = sum(len(g) for g in gts)
    for use_boxes in (True, False):
        ious = [box_iou_matrix([box(m) for m in c], [box(m) for m in g]).reshape(len(c), len(g))
                if use_boxes else mask_iou_matrix(c, g).reshape(len(c), len(g))
                for c, g in zip(cands, gts, strict=True)]
        prec, rec = ed.pooled_curves(ious, n_gt, 12)
        want = precision_recall_at(cands, gts, ks=range(1, 13), use_boxes=use_boxes)
        np.testing.assert_allclose(prec, [want[k][0] for k in range(1, 13)])
        np.testing.assert_allclose(rec, [want[k][1] for k in range(1, 13)])
        assert rec[-1] > 0


def _frame(name: str) -> EvalFrame:
    return EvalFrame(name, np.zeros((4, 4, 3), np.uint8), np.ones((4, 4), np.float32),
                     (4.0, 4.0, 1.5, 1.5), np.zeros((4, 4), np.int32), None)


def test_split_selection() -> None:
    assert ed.resolve_split('auto', Path('/data/mosd_dev')) == 'odd'
    assert ed.resolve_split('auto', Path('/data/other')) == 'all'
    assert ed.resolve_split('auto', None) == 'all'
    assert ed.resolve_split('even', Path('/data/mosd_dev')) == 'even'
    frames = [_frame(f'learn{i}') for i in (0, 1, 2, 3, 10, 11)]
    assert [f.name for f in ed.select_split(frames, 'odd')] == ['learn1', 'learn3', 'learn11']
    assert [f.name for f in ed.select_split(frames, 'even')] == ['learn0', 'learn2', 'learn10']
    assert len(list(ed.select_split(frames, 'all'))) == 6
    stamps = [_frame(str(1_700_000_000_000_000_000 + 7 * i)) for i in range(4)]
    assert [f.name for f in ed.select_split(stamps, 'odd', bag=True)] == \
        [stamps[1].name, stamps[3].name]  # bags: by position, not by the stamp's digits


def test_over_time_counts_distinct_instances() -> None:
    acc = ed._Acc(ed.DiscoveryConfig())
    hit, miss = 0.9, 0.1
    acc.frames = [ed._FrameIoU(np.array([[hit, miss]]), np.zeros((1, 2)), [1, 2]),
                  ed._FrameIoU(np.array([[hit, miss]]), np.zeros((1, 2)), [1, 3]),
                  ed._FrameIoU(np.zeros((0, 1)), np.zeros((0, 1)), [2]),
                  ed._FrameIoU(np.array([[miss, hit], [hit, miss]]), np.zeros((2, 2)), [2, 3])]
    ot = ed._over_time(acc, max_n=50)
    assert ot['discovered'] == [1, 1, 1, 3] and ot['objects_total'] == 3
    assert ed._over_time(acc, max_n=1)['discovered'] == [1, 1, 1, 2]


def test_frames_without_depth_or_gt_are_errors() -> None:
    f = _frame('a')
    f.instance_mask = None
    with pytest.raises(FramesError, match='no frames'):
        ed.evaluate_frames([f], methods=['M1'], rankings=[])
    g = _frame('b')
    g.intrinsics = None
    with pytest.raises(FramesError, match='intrinsics'):
        ed.evaluate_frames([g], methods=['M1'], rankings=[])
    with pytest.raises(ValueError, match='max_n'):
        ed.run(argparse.Namespace(max_n=0, methods=['M1'], rankings=[]), [])


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_mosd_dev_odd_frames() -> None:
    if not MOSD.is_dir():
        pytest.skip(f'{MOSD} not available')
    rc, res = _run(['discovery', '--frames', str(MOSD), '--json', '--methods', 'M1', 'M2',
                    'M4', '--rankings'])
    assert rc == 0
    # held-out split: the shipped SVM was trained on the even frames
    assert res['split'] == 'odd' and res['frames'] == 22 and 'over_time' not in res
    m = res['methods']
    # measured (docs/results/discovery.md), box IoU recall@50: M1 1.00, M2 0.93, M4 1.00;
    # mask IoU: M1 0.89, M2 0.82, M4 0.95; AUC M4 0.90
    for crit in ('box', 'mask'):
        get = (lambda d: d['recall_at']['50']) if crit == 'box' else \
            (lambda d: d['mask']['recall_at']['50'])
        assert get(m['M4']) >= get(m['M1']) and get(m['M4']) >= get(m['M2']), crit
    assert m['M4']['recall_at']['50'] >= 0.9
    assert m['M4']['mask']['recall_at']['50'] >= 0.85
    assert m['M4']['auc'] >= 0.8

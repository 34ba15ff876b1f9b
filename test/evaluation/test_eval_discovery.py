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
from sdp_ros.evaluation import discovery_recall as er
from sdp_ros.evaluation.discovery_metrics import precision_recall_at

DATA = Path(__file__).resolve().parents[3] / 'shared' / 'data'
MOSD = DATA / 'mosd_dev'
CLUTTER = DATA / 'mosd_clutter_dev'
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
    # the bag did not train the shipped model: it ranks (no cross-validation)
    assert res['r3']['scoring'] == 'model' and res['config'] == 'default'
    # per object-count bucket the same blocks; the buckets hold every frame
    assert set(res['buckets']) <= {'2-3', '4-7', '8+'}
    assert sum(b['frames'] for b in res['buckets'].values()) == res['frames']
    for b in res['buckets'].values():
        assert set(b['methods']) == {'M1', 'M2', 'M3', 'M4'}
        for d in b['methods'].values():
            _check_block(d)
    assert len(res['worst_frames']) == 6 and res['worst_frames'][0]['method'] == 'M4+R3'
    worst = [w['recall_at_20'] for w in res['worst_frames']]
    assert worst == sorted(worst)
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
    assert set(curves['buckets']) == set(res['buckets'])
    overlays = sorted((out / 'worst_frames').glob('*.png'))
    assert len(overlays) == 6 and overlays[0].read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_late_fusion_recalls_at_least_m1_and_m2_on_desk(desk_result) -> None:
    """On this 6-frame 256x192 bag M2 finds no object (recall@50 M1 0.57, M2 0.00 measured
    before the lead rule). Below 50 candidates M4 is behind M1 here: the default
    ``fusion_lead`` M2, chosen on Kinect frames, keeps the (useless) stereo-depth candidates
    of this tiny bag first; at 50 the colour candidates follow them. The committed 24-frame
    1024x768 desk bag: docs/results/discovery.md."""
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
        prec, rec = er.pooled_curves(ious, n_gt, 12)
        want = precision_recall_at(cands, gts, ks=range(1, 13), use_boxes=use_boxes)
        np.testing.assert_allclose(prec, [want[k][0] for k in range(1, 13)])
        np.testing.assert_allclose(rec, [want[k][1] for k in range(1, 13)])
        assert rec[-1] > 0


def _frame(name: str) -> EvalFrame:
    return EvalFrame(name, np.zeros((4, 4, 3), np.uint8), np.ones((4, 4), np.float32),
                     (4.0, 4.0, 1.5, 1.5), np.zeros((4, 4), np.int32), None)


def test_split_selection_and_buckets() -> None:
    frames = [_frame(f'learn{i}') for i in (0, 1, 2, 3, 10, 11)]
    assert [f.name for f in er.select_split(frames, 'odd')] == ['learn1', 'learn3', 'learn11']
    assert [f.name for f in er.select_split(frames, 'even')] == ['learn0', 'learn2', 'learn10']
    assert len(list(er.select_split(frames, 'all'))) == 6
    stamps = [_frame(str(1_700_000_000_000_000_000 + 7 * i)) for i in range(4)]
    assert [f.name for f in er.select_split(stamps, 'odd', bag=True)] == \
        [stamps[1].name, stamps[3].name]  # bags: by position, not by the stamp's digits
    assert [er.bucket_of(n) for n in (0, 1, 2, 3, 4, 7, 8, 16)] == \
        [None, None, '2-3', '2-3', '4-7', '4-7', '8+', '8+']


def test_scene_groups_by_support_plane() -> None:
    from sdp_ros.evaluation.discovery_pools import scene_groups, support_plane

    def plane(tilt_deg: float, d: float) -> tuple[np.ndarray, float]:
        a = np.radians(tilt_deg)
        return np.array([0.0, -np.cos(a), -np.sin(a)]), d

    planes = [plane(40.0, 0.59), plane(40.6, 0.592), plane(41.2, 0.594),  # a chain: one scene
              plane(45.0, 0.59), None, None, plane(40.0, 0.65)]
    folders = ['a', 'a', 'b', 'a', 'a', 'b', 'b']
    assert scene_groups(planes, folders) == [0, 0, 0, 1, 2, 3, 4]
    # the fitted plane of a synthetic table
    h, w = 60, 80
    fx = fy = 80.0
    cx, cy = 39.5, 29.5
    n, d0 = plane(40.0, -0.6)  # n points up (n_y < 0), the table is below: n . X < 0
    v, u = np.mgrid[0:h, 0:w]
    ray = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones((h, w))], -1)
    depth = (d0 / (ray @ n)).astype(np.float32)  # n . (z ray) = d
    depth[depth <= 0] = np.nan
    got = support_plane(depth, np.isfinite(depth), (fx, fy, cx, cy))
    assert got is not None
    assert float(got[0] @ n) > 0.9999 and got[1] == pytest.approx(d0, abs=1e-4)
    assert support_plane(depth, np.zeros((h, w), bool), (fx, fy, cx, cy)) is None


def test_fusion_offset_choice_prefers_never_worse() -> None:
    """On toy frames where depth finds both objects and colour only wrong candidates with
    higher scores, the chosen offset puts the colour candidates behind the depth ones."""
    from sdp_ros.algorithms.discovery_candidates import CandidatePool
    from sdp_ros.evaluation.discovery_pools import FramePools
    from sdp_ros.evaluation.discovery_training import choose_fusion_offset, ranked_recall_curve

    frame_pools, dec = [], []
    for k in range(4):
        gt = np.array([[10, 10, 29, 29], [40, 10, 59, 29]], np.float64)
        boxes = np.array([[10, 10, 29, 29], [40, 10, 59, 29],           # M2: both objects
                          [0, 35, 19, 54], [60, 35, 79, 54]], np.float64)  # M1: wrong
        blank = np.zeros((60, 80), np.float32)
        pool = CandidatePool((60, 80), blank, blank, None, [blank > 0] * 4,
                             ['M2', 'M2', 'M1', 'M1'], [1] * 4, boxes, None)
        frame_pools.append(FramePools('f', str(k), gt, [], {'M4': pool}))
        dec.append(np.array([0.5, 0.4, 1.5, 1.4]))
    off, info = choose_fusion_offset(frame_pools, dec)
    assert off < -1.0 and info['worst_margin'] == 0.0
    assert ranked_recall_curve(frame_pools, dec, ('M1', 'M2'), off, max_n=2).tolist() == [0.5, 1.0]
    assert ranked_recall_curve(frame_pools, dec, ('M1', 'M2'), 0.0, max_n=2).tolist() == [0.0, 0.0]


def test_summary_table_lists_methods_and_buckets(desk_result) -> None:
    _, res, _ = desk_result
    text = ed.summary_table(res)
    assert 'M4+R3' in text and 'R@20' in text and 'worst frames' in text
    for b in res['buckets']:
        assert f'objects {b}' in text


def test_over_time_counts_distinct_instances() -> None:
    acc = er._ConfigResults(er.DiscoveryConfig())
    hit, miss = 0.9, 0.1
    acc.frames = [er._FrameIoU(np.array([[hit, miss]]), np.zeros((1, 2)), [1, 2]),
                  er._FrameIoU(np.array([[hit, miss]]), np.zeros((1, 2)), [1, 3]),
                  er._FrameIoU(np.zeros((0, 1)), np.zeros((0, 1)), [2]),
                  er._FrameIoU(np.array([[miss, hit], [hit, miss]]), np.zeros((2, 2)), [2, 3])]
    ot = er._over_time(acc, max_n=50)
    assert ot['discovered'] == [1, 1, 1, 3] and ot['objects_total'] == 3
    assert er._over_time(acc, max_n=1)['discovered'] == [1, 1, 1, 2]


def test_frames_without_depth_or_gt_are_errors() -> None:
    f = _frame('a')
    f.instance_mask = None
    with pytest.raises(FramesError, match='no frames'):
        er.evaluate_frames([(None, f)], methods=['M1'], rankings=[])
    g = _frame('b')
    g.intrinsics = None
    with pytest.raises(FramesError, match='intrinsics'):
        er.evaluate_frames([(None, g)], methods=['M1'], rankings=[])
    with pytest.raises(ValueError, match='cv'):
        er.evaluate_frames([(None, g)], methods=['M1'], rankings=[], cv='maybe')
    with pytest.raises(ValueError, match='max_n'):
        ed.run(argparse.Namespace(max_n=0, methods=['M1'], rankings=[]), [])


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_mosd_cross_validated_run(tmp_path: Path) -> None:
    """Six frames of each real set: R3 is cross-validated (these frames trained the shipped
    model); with ``--cv off`` the command refuses them."""
    if not (MOSD.is_dir() and CLUTTER.is_dir()):
        pytest.skip(f'{MOSD} / {CLUTTER} not available')
    rc, res = _run(['discovery', '--frames', str(MOSD), '--extra-frames', str(CLUTTER),
                    '--limit', '6', '--json', '--methods', 'M1', 'M2', 'M4', '--rankings',
                    '--out', str(tmp_path)])
    assert rc == 0
    assert res['frames'] == 12 and res['r3']['scoring'].startswith('cross-validated')
    groups = res['r3']['groups']
    assert set(groups) == {f'mosd_dev/learn{i}' for i in range(6)} | {
        f'mosd_clutter_dev/test{i}' for i in (0, 2, 4, 6, 8, 10)}
    assert groups['mosd_dev/learn0'] == groups['mosd_dev/learn1']  # one camera pose
    assert groups['mosd_clutter_dev/test0'] != groups['mosd_dev/learn0']
    assert res['methods']['M4']['recall_at']['20'] >= 0.8
    assert len(list((tmp_path / 'worst_frames').glob('*.png'))) == 6
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        rc = evaluate.main(['discovery', '--frames', str(MOSD), '--limit', '2', '--cv', 'off',
                            '--methods', 'M4', '--rankings', '--json'])
    assert rc == 2  # refused: these frames trained the model

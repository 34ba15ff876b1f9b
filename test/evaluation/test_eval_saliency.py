"""``sdp-evaluate saliency``: contract, metrics plumbing, robot analysis, dev-set run."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sdp_ros.algorithms.bd_saliency import BdResult, Focus
from sdp_ros.data.frames import EvalFrame, FramesError
from sdp_ros.evaluation import cli as evaluate
from sdp_ros.evaluation import saliency as es
from sdp_ros.evaluation import saliency_robot as robot
from sdp_ros.evaluation.saliency_metrics import evaluate_dataset, evaluate_image

DEV = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'rgbd_sod_dev'
CONTRACT_METHODS = ('full', 'paper', 'rs_only', 'bd_only', 'FT', 'SR', 'RC', 'centre')


@pytest.fixture(scope='module')
def desk_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small generated Bumblebee-style desk bag (2 frames per sequence, 256x192)."""
    from sdp_ros.data import bag_gen
    out = tmp_path_factory.mktemp('eval_sal') / 'desk_small'
    return bag_gen.make_desk_bag(out, n_frames=2, width=256, height=192, progress=False)


@pytest.fixture(scope='module')
def desk_result(desk_bag: Path, tmp_path_factory: pytest.TempPathFactory
                ) -> tuple[dict, Path, int]:
    out = tmp_path_factory.mktemp('eval_sal_out')
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = evaluate.main(['saliency', '--bag', str(desk_bag), '--json', '--out', str(out)])
    lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
    assert len(lines) == 1  # exactly one JSON object on stdout
    return json.loads(lines[0]), out, rc


def test_command_on_generated_bag_returns_contract(desk_result) -> None:
    res, out, rc = desk_result
    assert rc == 0
    assert res['frames'] == 6 and res['frames_without_gt'] == 0
    for m in CONTRACT_METHODS:
        d = res['methods'][m]
        assert 0.0 <= d['f_adaptive'] <= 1.0 and 0.0 <= d['mae'] <= 1.0
        assert 'precision' not in d and 'recall' not in d  # arrays only in the --out file
    # robot analysis automatically for the desk sequences
    rob = res['robot']['full']
    assert set(rob['sequences']) == {'viewpoint', 'illumination', 'occlusion'}
    for block in rob['sequences'].values():
        for k in ('first_focus_on_object', 'first_focus_same_instance', 'order_kendall_tau',
                  'objects_found', 'f_adaptive', 'mae'):
            assert k in block
    assert 'bright_dim_same_first_focus' in rob['sequences']['illumination']
    assert rob['overall']['frames'] == 6
    # stream stability: 4 static segments (viewpoint, bright, dim, occlusion), 3 changes
    st = rob['stability']
    assert [(g['start'], g['end']) for g in st['segments']] == [(0, 2), (2, 3), (3, 4), (4, 6)]
    for mode in ('per_frame', 'tracked'):
        assert st[mode]['static_pairs'] == 2 and len(st[mode]['changes']) == 3
    assert {'id_kept', 'id_changed'} <= set(st['tracked'])
    assert 'stability' in res['robot']['paper']
    # per-image table
    assert [r['name'] for r in res['per_image']] == sorted(
        (r['name'] for r in res['per_image']), key=int)
    assert set(CONTRACT_METHODS) <= set(res['per_image'][0])
    # --out: the scalar JSON, the PR curves and the plot
    assert json.loads((out / 'saliency.json').read_text())['frames'] == 6
    curves = json.loads((out / 'saliency_pr_curves.json').read_text())
    for m in CONTRACT_METHODS:
        p, r = curves['methods'][m]['precision'], curves['methods'][m]['recall']
        assert len(p) == len(r) == 256
        assert r[0] == pytest.approx(1.0) and (np.diff(r) <= 1e-9).all()
    for name in ('saliency_pr.png', 'saliency_worst.png'):
        png = out / name
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size < 400_000
    rows = (out / 'saliency_per_image.csv').read_text().splitlines()
    assert len(rows) == 7 and rows[0].startswith('name,salient_frac,full_f_adaptive,full_mae')


def test_full_model_on_desk_bag(desk_result) -> None:
    """What holds on the desk scenes (measured, asserted with margin).

    Measured (6-frame 256x192 bag): F_adaptive full 0.698, paper 0.776, rs_only 0.680,
    bd_only 0.529, FT 0.721, SR 0.607, RC 0.809, centre 0.349; MAE full 0.117, paper 0.119,
    rs_only 0.188, bd_only 0.197, FT 0.258, SR 0.147, RC 0.156, centre 0.251. The full model has
    the lowest MAE and beats bd_only, SR and the centre prior on F; on these small rendered
    frames it does *not* beat the paper model, FT or RC on F, so that is not asserted.
    """
    res, _, _ = desk_result
    m = res['methods']
    for other in ('rs_only', 'bd_only', 'FT', 'SR', 'RC', 'centre'):
        assert m['full']['mae'] + 0.015 < m[other]['mae'], other
    assert m['full']['mae'] <= m['paper']['mae'] + 0.01
    assert m['full']['f_adaptive'] > m['bd_only']['f_adaptive'] + 0.1
    assert m['full']['f_adaptive'] > m['SR']['f_adaptive'] + 0.05
    assert m['full']['f_adaptive'] > m['centre']['f_adaptive'] + 0.2
    assert m['full']['f_adaptive'] > 0.65
    assert res['robot']['full']['overall']['first_focus_on_object'] >= 0.8


# --------------------------------------------------------------------------- pieces


def test_aggregate_equals_evaluate_dataset() -> None:
    rng = np.random.default_rng(3)
    pairs = []
    for _ in range(4):
        gt = np.zeros((30, 40), bool)
        gt[5:20, 10:25] = True
        sal = np.clip(gt * 0.7 + rng.uniform(0, 0.5, gt.shape), 0, 1)
        pairs.append((sal, gt))
    want = evaluate_dataset(pairs)
    got = es.aggregate([evaluate_image(s, g) for s, g in pairs])
    for k, v in want.items():
        np.testing.assert_allclose(got[k], v)


def test_kendall_tau() -> None:
    assert robot.kendall_tau([1, 2, 3], [1, 2, 3]) == 1.0
    assert robot.kendall_tau([1, 2, 3], [3, 2, 1]) == -1.0
    assert robot.kendall_tau([1, 2, 3], [2, 1, 3]) == pytest.approx(1 / 3)
    assert robot.kendall_tau([1, 2, 5], [2, 7, 1]) == -1.0  # common items only
    assert robot.kendall_tau([1], [1, 2]) is None


def _result(labels: np.ndarray, order: list[int]) -> BdResult:
    foci = []
    for rank, lbl in enumerate(order, start=1):
        ys, xs = np.nonzero(labels == lbl)
        foci.append(Focus(rank, lbl, (float(xs.mean()), float(ys.mean())), 1.0 / rank,
                          int(xs.size), (int(xs.min()), int(ys.min()),
                                         int(xs.max() - xs.min() + 1),
                                         int(ys.max() - ys.min() + 1))))
    return BdResult(np.zeros(labels.shape, np.float32), labels, np.zeros(labels.max() + 1),
                    foci)


def test_focus_instances_and_robot_stats() -> None:
    labels = np.zeros((20, 30), np.int32)
    labels[2:8, 2:8] = 1      # on instance 1
    labels[10:18, 12:20] = 2  # on instance 2 (mostly)
    labels[0:20, 25:30] = 3   # background strip
    inst = np.zeros((20, 30), np.int32)
    inst[2:8, 2:8] = 1
    inst[10:18, 13:20] = 2
    inst[0:3, 26:29] = 3      # a non-salient instance (e.g. the occluding hand)
    salient = (inst == 1) | (inst == 2)
    r = _result(labels, [2, 3, 1])
    assert robot.focus_instances(r, inst, salient) == [2, 0, 1]
    sc = evaluate_image(salient.astype(float), salient)
    mk = robot.RobotFrame
    frames = [mk('viewpoint', 'bright', 0, [2, 0, 1], 2, sc),
              mk('viewpoint', 'bright', 1, [2, 1], 2, sc),
              mk('viewpoint', 'bright', 2, [1, 2], 2, sc),
              mk('viewpoint', 'bright', 3, [0, 1], 2, sc)]
    out = robot.robot_analysis(frames)['sequences']['viewpoint']
    assert out['first_focus_on_object'] == 0.75
    assert out['first_focus_same_instance'] == pytest.approx(1 / 3)
    # orders [2,1] [2,1] [1,2] [1] -> tau 1, -1 (the last pair has one common item)
    assert out['order_kendall_tau'] == 0.0 and out['order_pairs'] == 2
    assert out['objects_found'] == pytest.approx((1 + 1 + 1 + 0.5) / 4)


def test_stability_analysis_segments_latency_and_ids() -> None:
    sc = evaluate_image(np.ones((4, 4)), np.ones((4, 4), bool))
    mk = robot.RobotFrame

    def fr(seq: str, illum: str, pf: int, tr: int, fid: int) -> robot.RobotFrame:
        return mk(seq, illum, None, [pf], 1, sc, [tr], [fid])

    frames = [fr('viewpoint', 'bright', 1, 1, 7), fr('viewpoint', 'bright', 2, 1, 7),
              fr('viewpoint', 'bright', 1, 1, 7),
              # change: the per-frame model mostly puts object 2 first
              fr('illumination', 'bright', 1, 1, 7), fr('illumination', 'bright', 2, 1, 7),
              fr('illumination', 'bright', 2, 2, 9), fr('illumination', 'bright', 2, 2, 9),
              # change: object 3 never comes first in the tracked stream
              fr('illumination', 'dim', 3, 2, 9), fr('illumination', 'dim', 3, 2, 9)]
    st = robot.stability_analysis(frames)
    assert [(g['start'], g['end'], g['target']) for g in st['segments']] == [
        (0, 3, 1), (3, 7, 2), (7, 9, 3)]
    pf, tr = st['per_frame'], st['tracked']
    assert pf['static_pairs'] == tr['static_pairs'] == 6
    assert pf['static_same_first'] == pytest.approx(3 / 6)
    assert tr['static_same_first'] == pytest.approx(5 / 6)
    assert [c['latency'] for c in pf['changes']] == [1, 0]
    assert [c['latency'] for c in tr['changes']] == [2, None] and tr['max_latency'] is None
    assert tr['id_kept'] == 1.0 and tr['id_kept_pairs'] == 5
    assert tr['id_changed'] == 1.0 and tr['id_changed_pairs'] == 1
    # without tracking only the per-frame block
    plain = [mk(f.sequence, f.illumination, None, f.foci, 1, sc) for f in frames]
    assert 'tracked' not in robot.stability_analysis(plain)
    # with scores the target is the most salient object on average, not the most often first:
    # object 2 is first in 2 of 3 frames by a hair, object 1 is far ahead in the third
    scored = [mk('s', 'bright', None, [2, 1], 1, sc, focus_scores=[1.0, 0.97]),
              mk('s', 'bright', None, [2, 1], 1, sc, focus_scores=[1.0, 0.96]),
              mk('s', 'bright', None, [1, 2], 1, sc, focus_scores=[1.0, 0.5])]
    assert robot.stability_analysis(scored)['segments'][0]['target'] == 1


def test_worst_frames_order() -> None:
    rows = [{'name': str(i), 'salient_frac': 0.1,
             'full': {'f_adaptive': f, 'mae': m}} for i, (f, m) in
            enumerate([(0.9, 0.05), (0.3, 0.2), (0.6, 0.1), (0.3, 0.1)])]
    assert es.worst_frames({'per_image': rows}, 'full', 2) == [1, 3]


def test_no_ground_truth_is_an_error() -> None:
    f = EvalFrame('a', np.zeros((8, 8, 3), np.uint8), np.ones((8, 8), np.float32), None, None,
                  None)
    empty = EvalFrame('b', f.color_bgr, f.depth_m, None, None, np.zeros((8, 8), bool))
    with pytest.raises(FramesError):
        es.evaluate_frames([f, empty], ['FT'])


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_dev_set_rgbd_sod(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    if not DEV.is_dir():
        pytest.skip(f'{DEV} not available')
    rc = evaluate.main(['saliency', '--frames', str(DEV), '--json'])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert res['frames'] == 5 and 'robot' not in res
    m = res['methods']
    assert set(CONTRACT_METHODS) <= set(m)
    # measured (docs/results/saliency.md; the defaults were chosen on this set and two others):
    # F full 0.78, paper 0.64, the others 0.49-0.71; MAE full 0.08, the others 0.12-0.28
    for other in ('paper', 'rs_only', 'bd_only', 'FT', 'SR', 'RC', 'centre'):
        assert m['full']['f_adaptive'] > m[other]['f_adaptive'] + 0.03, other
        assert m['full']['mae'] < m[other]['mae'], other
    assert m['full']['f_adaptive'] >= 0.70 and m['full']['mae'] <= 0.12

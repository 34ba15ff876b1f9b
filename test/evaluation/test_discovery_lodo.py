"""Leave-one-dataset-out protocol of :mod:`sdp_ros.evaluation.discovery_lodo`: the splits, that
no row is scored by a model or a lead chosen on its own dataset (extra rows use the model of the
dataset they were made from), the lead choice, and the scores of the rows, on generated candidate
pools (no data folder needed; the real SVM training runs on them)."""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.algorithms.discovery_candidates import CandidatePool
from sdp_ros.algorithms.discovery_features import DEFAULT_FEATURE_NAMES
from sdp_ros.evaluation import discovery_lodo as lodo
from sdp_ros.evaluation.discovery_pools import FramePools

H, W = 48, 64
D = len(DEFAULT_FEATURE_NAMES)


def test_lodo_splits_hold_out_each_dataset_once() -> None:
    assert lodo.lodo_splits(['a', 'b', 'c']) == [('a', ('b', 'c')), ('b', ('a', 'c')),
                                                 ('c', ('a', 'b'))]
    assert lodo.lodo_splits(['x', 'y']) == [('x', ('y',)), ('y', ('x',))]
    with pytest.raises(ValueError, match='at least 2'):
        lodo.lodo_splits(['a'])
    with pytest.raises(ValueError, match='distinct'):
        lodo.lodo_splits(['a', 'b', 'a'])


def _pool(boxes: list[tuple[int, int, int, int]], sources: list[str],
          good: list[bool], rng: np.random.Generator) -> CandidatePool:
    masks = []
    for x0, y0, x1, y1 in boxes:
        m = np.zeros((H, W), bool)
        m[y0:y1 + 1, x0:x1 + 1] = True
        masks.append(m)
    # features: column 0 separates the objects from the junk, the rest is noise
    feats = rng.normal(0.0, 0.3, (len(boxes), D))
    feats[:, 0] += np.where(good, 3.0, -3.0)
    return CandidatePool((H, W), np.zeros((H, W), np.float32), np.zeros((H, W), np.float32),
                         None, masks, sources, [1] * len(boxes),
                         np.asarray(boxes, np.float64).reshape(-1, 4), feats,
                         DEFAULT_FEATURE_NAMES)


def _frame(folder: str, k: int, rng: np.random.Generator, strong: str = 'M2') -> FramePools:
    """Three objects; the ``strong`` source proposes all three, the weak one the first only
    (plus junk); M3 proposes two."""
    objs = [(2, 2, 13, 13), (20, 4, 33, 15), (40, 20, 55, 35)]
    weak = 'M1' if strong == 'M2' else 'M2'
    junk = [(int(x), int(y), int(x) + 5, int(y) + 5)
            for x, y in zip(rng.integers(0, 50, 4), rng.integers(0, 36, 4), strict=True)]
    boxes = objs + [objs[0]] + junk
    sources = [strong] * 3 + [weak] + [weak, weak, strong, strong]
    good = [True] * 4 + [False] * 4
    m3 = _pool(objs[:2] + junk[:2], ['M3'] * 4, [True, True, False, False], rng)
    gt = np.asarray(objs, np.float64)
    return FramePools(folder, f'f{k}', gt, [], {'M4': _pool(boxes, sources, good, rng),
                                                'M3': m3})


def _datasets(rng: np.random.Generator) -> dict[str, list[FramePools]]:
    return {name: [_frame(name, k, rng) for k in range(6)] for name in ('a', 'b', 'c')}


def test_no_row_is_scored_by_a_model_trained_on_its_dataset(monkeypatch: pytest.MonkeyPatch
                                                               ) -> None:
    rng = np.random.default_rng(0)
    pools = _datasets(rng)
    extra = {'a_stereo': ('a', [_frame('a_stereo', k, rng) for k in range(3)])}
    trained: list[set[str]] = []
    real_fit = lodo.fit_model

    def spy(frame_pools, *args, **kwargs):  # the real training, recording its frames
        trained.append({fp.folder for fp in frame_pools})
        return real_fit(frame_pools, *args, **kwargs)

    monkeypatch.setattr(lodo, 'fit_model', spy)
    res = lodo.run_lodo(pools, extra)
    assert trained == [{'b', 'c'}, {'a', 'c'}, {'a', 'b'}]
    rows = res['rows']
    assert list(rows) == ['a', 'a_stereo', 'b', 'c']
    assert rows['a']['trained_on'] == rows['a_stereo']['trained_on'] == ['b', 'c']
    assert rows['c']['trained_on'] == ['a', 'b']
    assert [r['chooses'] for r in rows.values()] == [True, False, True, True]
    for r in rows.values():
        assert r['lead'] == 'M2'  # the strong source of the training frames
        cols = r['columns']
        assert set(cols) == set(lodo.COLUMNS) | {'M4 lead M1'}  # the lead not chosen
        rec = {c: cols[c]['recall_at'] for c in cols}
        # M2 proposes every object; M1 one of three; M3 two of three
        assert rec['M2']['5'] == 1.0 and rec['M1']['50'] == pytest.approx(1 / 3)
        assert rec['M3']['50'] == pytest.approx(2 / 3)
        for k in ('1', '5', '10', '20', '50'):
            assert rec['M4'][k] >= max(rec['M1'][k], rec['M2'][k], rec['M3'][k])
            assert rec['M4 lead M1'][k] >= rec['M1'][k]  # M1's own list first
        # M2's novel objects follow M1's list (M1 has 3 candidates here)
        assert rec['M4 lead M1']['5'] == 1.0 and rec['M4 lead M1']['1'] <= 1 / 3
        assert cols['M4']['buckets']['2-3']['objects'] == cols['M4']['objects']
    assert rows['a_stereo']['columns']['M4']['frames'] == 3
    table = lodo.markdown_tables(res)
    assert '**a_stereo** (trained on b, c; lead M2; 3 frames, 9 objects)' in table


def test_the_lead_is_the_better_source_of_the_training_frames() -> None:
    rng = np.random.default_rng(1)
    for strong in ('M1', 'M2'):
        fps = [_frame('t', k, rng, strong) for k in range(6)]
        model = lodo.fit_model(fps, [k % 2 for k in range(6)], DEFAULT_FEATURE_NAMES)
        lead, auc = lodo.choose_lead(fps, model, lodo.DiscoveryConfig(), 20)
        assert lead == strong, auc
        assert auc[strong] > auc['M1' if strong == 'M2' else 'M2']


def test_a_generated_bag_is_one_dataset(tmp_path) -> None:
    """A bag directory (``metadata.yaml``) is read as a dataset named by the bag: its frames'
    pools are cached and read back."""
    from sdp_ros.data import bag_gen

    bag = bag_gen.make_desk_bag(tmp_path / 'desk_small', n_frames=1, width=160, height=120,
                                progress=False)
    cache = tmp_path / 'cache'
    fps = lodo._load_pools(bag, lodo.DiscoveryConfig(), DEFAULT_FEATURE_NAMES, cache, 'default')
    assert len(fps) == 3 and {fp.folder for fp in fps} == {bag.name}
    assert all(set(fp.pools) == {'M4', 'M3'} and len(fp.gt_boxes) for fp in fps)
    assert (cache / f'{bag.name}.default.pkl').is_file()
    again = lodo._load_pools(bag, lodo.DiscoveryConfig(), DEFAULT_FEATURE_NAMES, cache,
                             'default')
    assert [fp.key for fp in again] == [fp.key for fp in fps]

"""Leave-one-dataset-out choice of SDP's extent defaults: the rule on hand-made scores, and
the grid scoring on generated depth (no shared data)."""
from __future__ import annotations

import numpy as np

from sdp_ros.data.frames import EvalFrame
from sdp_ros.evaluation import sdp_lodo


def row(margin: int, recall: float | None, kept: float, per_m: float = 0.0) -> dict:
    return {'margin_px': margin, 'margin_px_per_m': per_m, 'side_search_px': 0,
            'object_recall': recall, 'pixels_kept': kept}


# three configurations: 0 (cuts people), 1 (a depth margin), 2 (a big fixed margin)
RESULTS = {
    'table': [row(0, 1.0, 0.60), row(0, 1.0, 0.62, 2.0), row(32, 1.0, 0.80)],
    'corridor': [row(0, 0.30, 0.18), row(0, 1.0, 0.29, 2.0), row(32, 1.0, 0.26)],
    'outdoor': [row(0, 1.0, 0.75), row(0, 1.0, 0.80, 2.0), row(32, 1.0, 0.79)],
    'unlabelled': [row(0, None, 0.90), row(0, None, 0.91, 2.0), row(32, None, 0.93)],
}


def test_choose_feasible_lowest_pixels_with_budget():
    sets = list(RESULTS)
    assert sdp_lodo.choose(RESULTS, sets, ['table']) == 1  # 2 breaks the table's budget
    assert sdp_lodo.choose(RESULTS, sets) == 1  # lower mean kept than 2 (0.655 vs 0.695)
    assert sdp_lodo.choose(RESULTS, ['table', 'outdoor']) == 0  # nobody is cut there
    # nothing feasible: the best worst-case recall, then the fewest pixels
    assert sdp_lodo.choose(RESULTS, ['corridor'], min_recall=1.1) == 2
    assert sdp_lodo.choose(RESULTS, ['table', 'corridor'], min_recall=1.1) == 1


def test_fewer_terms_break_ties():
    tie = {'a': [row(8, 1.0, 0.5, 1.0), row(8, 1.0, 0.5)]}
    assert sdp_lodo.choose(tie, ['a']) == 1


def test_leave_one_out_scores_each_set_on_a_choice_made_without_it():
    res = sdp_lodo.leave_one_out(RESULTS, ['table', 'corridor', 'outdoor'], ['table'])
    assert res['folds']['corridor'] is RESULTS['corridor'][0]  # chosen without it: cut
    # chosen on corridor + outdoor, where the fixed margin keeps fewer pixels: the held-out
    # table shows its cost (0.80 kept, over the budget it was not chosen under)
    assert res['folds']['table'] is RESULTS['table'][2]
    assert res['chosen'] == {'margin_px': 0, 'margin_px_per_m': 2.0, 'side_search_px': 0}
    assert res['all']['unlabelled'] is RESULTS['unlabelled'][1]  # scored, never chosen on


def test_score_grid_on_a_generated_person_by_a_wall():
    d = np.full((720, 1280), 4.0, np.float32)
    d[100:660, 400:600] = 3.8  # sides too weak for the edge test
    d[200:500, 420:580] = 2.0
    f = EvalFrame('p', np.zeros((720, 1280, 3), np.uint8), d, None, None, None,
                  [(400, 200, 200, 300)], [3.8])
    grid = [{'margin_px': 0, 'margin_px_per_m': 0.0, 'side_search_px': 0},
            {'margin_px': 0, 'margin_px_per_m': 0.0, 'side_search_px': 32}]
    rows = sdp_lodo.score_grid([f], grid, 'person')
    assert [r['object_recall'] for r in rows[:2]] == [0.0, 1.0]
    assert rows[-1]['paper'] and rows[0]['gt_objects'] == 1
    assert 0 < rows[0]['pixels_kept'] < rows[1]['pixels_kept'] < 0.2

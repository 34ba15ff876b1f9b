"""``sdp-benchmark`` for the SDP cores prints their ratio to a copy of a 720p frame.

No timing is asserted (benchmarks only): the test checks that the copy reference is measured in
the same run and that both SDP core rows (default and paper) report their ratio to it.
"""
from __future__ import annotations

import json

from sdp_ros.tools import benchmark


def test_sdp_cores_report_their_ratio_to_a_frame_copy(tmp_path, capsys) -> None:
    assert benchmark.main(['--no-nodes', '--only', 'sdp_core', 'sdp_core_paper',
                           '--resolutions', '320x240', '--repeats', '3',
                           '--out', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.strip().startswith('sdp_core')]
    assert len(rows) == 2 and all('x copy' in ln for ln in rows), out
    report = json.loads((tmp_path / 'benchmark.json').read_text())
    copy = report['cores'][benchmark.COPY_NAME][benchmark.COPY_RES]['median_ms']
    assert copy > 0
    for name in ('sdp_core', 'sdp_core_paper'):
        stats = report['cores'][name]['320x240']
        assert stats['ratio_to_copy_720p'] == stats['median_ms'] / copy

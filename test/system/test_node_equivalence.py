"""tools/node_equivalence.py finds every kind of difference between two demo output folders."""
from __future__ import annotations

from pathlib import Path
import sys

from mcap.writer import Writer
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'tools'))
import node_equivalence  # noqa: E402

Messages = dict[str, list[tuple[int, bytes]]]


def _write(path: Path, topics: Messages) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open('wb') as f:
        w = Writer(f)
        w.start()
        for topic, msgs in topics.items():
            cid = w.register_channel(topic=topic, message_encoding='cdr', schema_id=0)
            for t, data in msgs:
                w.add_message(channel_id=cid, log_time=t, publish_time=t, data=data)
        w.finish()


BASE: Messages = {'/n/rois': [(1, b'a'), (2, b'b')], '/n/mask': [(1, b'm'), (2, b'n')]}


@pytest.mark.parametrize('change, expect', [
    (lambda m: m, 'same'),
    (lambda m: {**m, '/n/rois': [(1, b'a'), (2, b'c')]}, '1 of 2 messages differ, first #1'),
    (lambda m: {**m, '/n/rois': [(1, b'a'), (3, b'b')]}, '(stamp differs)'),
    (lambda m: {**m, '/n/rois': [(1, b'a')]}, '2 vs 1 messages'),
    (lambda m: {'/n/rois': m['/n/rois']}, 'topic /n/mask only in the reference'),
    (lambda m: {**m, '/n/x': [(1, b'x')]}, 'topic /n/x only in the new run'),
])
def test_differences_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                              change: object, expect: str) -> None:
    _write(tmp_path / 'ref' / 'bag' / 'node' / 'outputs.mcap', BASE)
    _write(tmp_path / 'new' / 'bag' / 'node' / 'outputs.mcap', change(BASE))  # type: ignore
    rc = node_equivalence.main([str(tmp_path / 'ref'), str(tmp_path / 'new')])
    out = capsys.readouterr().out
    assert expect in out
    assert rc == (0 if expect == 'same' else 1)


def test_missing_run_and_empty_reference(tmp_path: Path) -> None:
    _write(tmp_path / 'ref' / 'bag' / 'node' / 'outputs.mcap', BASE)
    (tmp_path / 'new').mkdir()
    assert node_equivalence.main([str(tmp_path / 'ref'), str(tmp_path / 'new')]) == 1
    assert node_equivalence.main([str(tmp_path / 'new'), str(tmp_path / 'ref')]) == 1

"""Every relative link and image in README.md and docs/**/*.md points at something that exists.

A link ``[text](path)``, an image ``![alt](path)``, a reference definition ``[id]: path`` or an
HTML ``<img src>`` / ``<a href>`` is checked when its target is relative: the file (or folder)
must exist inside the repository, and an ``#anchor`` into a Markdown file (or ``#anchor`` alone,
into the same file) must name one of its headings, slugged as GitHub does. ``http(s):`` and
``mailto:`` targets are not checked (no network); any other scheme and absolute paths are
reported, since they cannot resolve in a clone. Links inside code spans and fenced code blocks
are not links and are skipped.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
import re
from urllib.parse import unquote

REPO = Path(__file__).resolve().parents[2]

_FENCE = re.compile(r'^\s{0,3}(`{3,}|~{3,})')
_CODE_SPAN = re.compile(r'(`+)(?:.+?)\1')
_TARGET = r'(<[^>\n]*>|[^\s()]+(?:\([^\s()]*\)[^\s()]*)*)(?:\s+(?:"[^"]*"|\'[^\']*\'))?'
_IMAGE = re.compile(r'!\[[^\]]*\]\(\s*' + _TARGET + r'\s*\)')
_LINK = re.compile(r'\[[^\]]*\]\(\s*' + _TARGET + r'\s*\)')
_REF_DEF = re.compile(r'^\s{0,3}\[[^\]]+\]:\s*(<[^>]*>|\S+)')
_HTML = re.compile(r'<(img|a)\b[^>]*?\b(src|href)\s*=\s*["\']([^"\']*)["\']', re.IGNORECASE)
_HTML_ID = re.compile(r'<[a-z]+\b[^>]*?\b(?:id|name)\s*=\s*["\']([^"\']+)["\']', re.IGNORECASE)
_ATX = re.compile(r'^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$')
_SETEXT = re.compile(r'^\s{0,3}(=+|-+)\s*$')
_SCHEME = re.compile(r'^[A-Za-z][A-Za-z0-9+.-]*:')
_UNCHECKED_SCHEMES = ('http:', 'https:', 'mailto:')


@dataclass(frozen=True)
class Link:
    """One link target found in a Markdown text."""

    line: int
    kind: str  # 'link', 'image', 'reference' or 'html'
    target: str


def prose_lines(text: str, blank_code_spans: bool = True) -> Iterator[tuple[int, str]]:
    """``(line number, line)`` outside fenced code blocks, code spans blanked out if asked."""
    fence = ''
    for number, line in enumerate(text.splitlines(), start=1):
        m = _FENCE.match(line)
        if fence:
            if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence):
                fence = ''
            continue
        if m:
            fence = m.group(1)
            continue
        if blank_code_spans:
            line = _CODE_SPAN.sub(lambda c: ' ' * len(c.group(0)), line)
        yield number, line


def find_links(text: str) -> list[Link]:
    """Every link, image, reference definition and HTML link / image in ``text``."""
    links: list[Link] = []
    for number, line in prose_lines(text):
        for m in _IMAGE.finditer(line):
            links.append(Link(number, 'image', m.group(1)))
        rest = _IMAGE.sub('IMAGE', line)  # so that [![alt](img)](target) finds the target
        for m in _LINK.finditer(rest):
            links.append(Link(number, 'link', m.group(1)))
        m = _REF_DEF.match(line)
        if m:
            links.append(Link(number, 'reference', m.group(1)))
        for m in _HTML.finditer(line):
            links.append(Link(number, 'image' if m.group(1).lower() == 'img' else 'html',
                              m.group(3)))
    return [Link(k.line, k.kind, k.target.strip('<>')) for k in links]


def github_slug(heading: str) -> str:
    """The anchor GitHub gives a heading: rendered text, lower case, punctuation dropped."""
    text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading)  # links and images -> text
    text = re.sub(r'<[^>]+>', '', text).replace('`', '').replace('*', '')
    text = re.sub(r'[^\w\- ]', '', text.strip().lower())
    return text.replace(' ', '-')


def heading_anchors(text: str) -> set[str]:
    """Anchors of every heading in ``text`` (repeats get ``-1``, ``-2``, ...) and HTML ids."""
    anchors: set[str] = set()
    seen: dict[str, int] = {}
    previous = ''
    for _, line in prose_lines(text, blank_code_spans=False):
        title = None
        m = _ATX.match(line)
        if m:
            title = m.group(2)
        elif _SETEXT.match(line) and previous.strip() and not previous.lstrip().startswith('|'):
            title = previous.strip()
        if title is not None:
            slug = github_slug(title)
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            anchors.add(slug if n == 0 else f'{slug}-{n}')
        anchors.update(_HTML_ID.findall(line))
        previous = '' if m else line
    return anchors


@cache
def anchors_of_file(path: Path) -> frozenset[str]:
    return frozenset(heading_anchors(path.read_text(encoding='utf-8')))


def check_text(text: str, source: Path, root: Path = REPO,
               anchors_of: Callable[[Path], frozenset[str]] = anchors_of_file) -> list[str]:
    """Problems (``'file:line: kind target: why'``) with the relative links of ``text``.

    ``source`` is the path the text would have (links resolve from its folder); ``root`` the
    repository, which no link may leave.
    """
    problems: list[str] = []
    root = root.resolve()
    try:
        name = source.resolve().relative_to(root).as_posix()
    except ValueError:
        name = str(source)
    own_anchors = heading_anchors(text)
    for link in find_links(text):
        target = link.target

        def bad(why: str, link: Link = link) -> None:
            problems.append(f'{name}:{link.line}: {link.kind} {link.target!r}: {why}')

        if target.lower().startswith(_UNCHECKED_SCHEMES):
            continue
        if not target:
            bad('empty target')
            continue
        if _SCHEME.match(target):
            bad('not a relative path (only http(s) and mailto links may leave the repo)')
            continue
        path_part, _, anchor = target.partition('#')
        path_part = unquote(path_part.split('?', 1)[0])
        if path_part.startswith('/'):
            bad('absolute path; use a path relative to the Markdown file')
            continue
        if path_part:
            resolved = (source.parent / path_part).resolve()
            if resolved != root and root not in resolved.parents:
                bad('points outside the repository')
                continue
            if not resolved.exists():
                bad('no such file')
                continue
            if anchor and resolved.suffix.lower() == '.md' and resolved.is_file() \
                    and unquote(anchor).lower() not in anchors_of(resolved):
                bad(f'no heading with anchor #{anchor} in {resolved.name}')
        elif link.kind == 'image':
            bad('image without a path')
        elif unquote(anchor).lower() not in own_anchors:
            bad(f'no heading with anchor #{anchor} in this file')
    return problems


def doc_files(root: Path = REPO) -> list[Path]:
    return [root / 'README.md', *sorted((root / 'docs').rglob('*.md'))]


def test_every_relative_link_and_image_resolves() -> None:
    problems: list[str] = []
    links = 0
    for path in doc_files():
        text = path.read_text(encoding='utf-8')
        links += len(find_links(text))
        problems += check_text(text, path)
    assert links > 50, f'only {links} links found: is the link parser broken?'
    assert not problems, 'broken links:\n' + '\n'.join(problems)


def test_readme_links_the_node_result_and_design_docs() -> None:
    targets = {k.target.partition('#')[0]
               for k in find_links((REPO / 'README.md').read_text(encoding='utf-8'))}
    nodes = {Path(p).stem for p in targets if p.startswith('docs/nodes/')}
    assert {'sdp_node', 'people_detector', 'discovery_node', 'saliency_node',
            'passthrough_node'} <= nodes, nodes
    assert any(p.startswith('docs/results/') for p in targets)
    assert 'docs/design.md' in targets


def test_checker_reports_a_broken_link_and_a_broken_image(tmp_path: Path) -> None:
    (tmp_path / 'docs').mkdir()
    (tmp_path / 'docs' / 'there.md').write_text('# There\n\n## A section\n', encoding='utf-8')
    (tmp_path / 'pic.png').write_bytes(b'\x89PNG')
    text = '\n'.join([
        '# Title',
        'A [good link](docs/there.md), a [good anchor](docs/there.md#a-section), an',
        '![good image](pic.png) and [one to this file](#title).',
        'A [broken link](docs/missing.md) and a broken image ![gone](docs/images/gone.png).',
        '[bad anchor](docs/there.md#no-such-section), [bad local anchor](#nowhere),',
        '[outside](../elsewhere.md), [absolute](/etc/hosts), [file](file:///tmp/x.md).',
        'Not checked: [web](https://example.com/x.md), [mail](mailto:a@example.com),',
        '`[code span](missing_in_code.md)` and',
        '```', '[fenced](missing_in_fence.md)', '```',
    ])
    problems = check_text(text, tmp_path / 'README.md', root=tmp_path,
                          anchors_of=lambda p: frozenset(heading_anchors(p.read_text())))
    joined = '\n'.join(problems)
    assert "README.md:4: link 'docs/missing.md': no such file" in joined
    assert "README.md:4: image 'docs/images/gone.png': no such file" in joined
    assert "'docs/there.md#no-such-section': no heading with anchor" in joined
    assert "'#nowhere': no heading with anchor" in joined
    assert "'../elsewhere.md': points outside the repository" in joined
    assert "'/etc/hosts': absolute path" in joined
    assert "'file:///tmp/x.md': not a relative path" in joined
    assert len(problems) == 7, joined  # nothing else: the good and unchecked links pass


def test_github_slugs() -> None:
    assert github_slug('sdp_node — Salient Depth Partitioning') == \
        'sdp_node--salient-depth-partitioning'
    assert github_slug('Choosing `margin_px` (for *SDP* users)') == \
        'choosing-margin_px-for-sdp-users'
    assert github_slug('[Results](docs/results/sdp.md): 1.5x!') == 'results-15x'
    assert github_slug('Soak (`sdp_ros/tools/soak.py`)') == 'soak-sdp_rostoolssoakpy'
    text = '# Tests\n\n## Tests\n\nSetext\n------\n\n```\n# not a heading\n```\n'
    assert heading_anchors(text) == {'tests', 'tests-1', 'setext'}


def test_links_inside_images_and_reference_definitions_are_found() -> None:
    text = '[![badge](img/a.png)](docs/b.md)\n\n[ref]: docs/c.md "title"\n<img src="d.png">\n'
    assert [(k.kind, k.target) for k in find_links(text)] == [
        ('image', 'img/a.png'), ('link', 'docs/b.md'), ('reference', 'docs/c.md'),
        ('image', 'd.png')]

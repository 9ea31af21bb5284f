"""Griffe extension of the API reference (docs/api/mkdocs.yml): tipcue's docstrings, read as written.

The docstrings are plain text with a few reStructuredText habits, which Markdown would misread:

* Sphinx roles (``:class:`AttitudeSim```, ``:func:`~tipcue.rl.load_policy```): a link to the object's
  entry in the reference where the name resolves from the docstring's scope and the object is
  documented there, else the name as code. Never a broken link, so never a build warning.
* Brackets of shapes and units (``[S, 3] [rad/s]``): Markdown takes ``[a] [b]`` for a reference
  link. The second bracket is escaped, so that both print as written.
* Literal blocks (a paragraph ending in ``::`` and the indented block under it): a fenced code block.

Code (inline ````...```` and fenced blocks) is left untouched.
"""

from __future__ import annotations

import html
import re
import textwrap

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|data|attr|exc|obj):`(?P<text>[^`]+)`")
REFERENCE_LINK = re.compile(r"\](\s?)\[")  # "[S, 3] [rad/s]": Markdown's [text] [label]


def _resolved_path(name: str, obj: griffe.Object, defined: list[str]) -> str | None:
    """The canonical path of what ``name`` names, seen from ``obj``'s docstring, or None.

    In order: a member of a scope around ``obj`` (itself, its class, module, packages), an absolute
    path, then the only object of ``defined`` (the paths of everything the package defines) whose
    path ends with ``name``, looking under the nearest package first; that finds the names a package
    exports lazily, through a module ``__getattr__`` (``tipcue.EnvConfig``, ``tipcue.rl.PPOTrainer``).
    """
    name = name.lstrip(".")
    scope = obj
    while scope is not None:
        try:
            return scope[name].canonical_path
        except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
            scope = scope.parent
    try:
        return obj.modules_collection[name].canonical_path
    except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        pass
    scope = obj if obj.is_package else obj.package if obj.is_module else obj.module.package
    while scope is not None:
        relative = name[len(scope.path) + 1 :] if name.startswith(scope.path + ".") else name
        found = [path for path in defined if path.startswith(scope.path + ".") and path.endswith("." + relative)]
        if len(found) == 1:
            return found[0]
        scope = scope.parent
    return None


def _role(match: re.Match, obj: griffe.Object, defined: list[str]) -> str:
    text = match["text"]
    if "<" in text and text.endswith(">"):  # :func:`label <target>`
        label, target = text[:-1].split("<", 1)
        label, target = label.strip(), target.strip().lstrip("~")
    else:
        target = text.lstrip("~")
        label = target.rsplit(".", 1)[-1] if text.startswith("~") else target.lstrip(".")
    code = f"<code>{html.escape(label)}</code>"
    path = _resolved_path(target, obj, defined)
    if path is None:
        return code
    return f'<autoref identifier="{html.escape(path)}" optional>{code}</autoref>'


PROSE_TOKEN = re.compile(rf"(?P<role>{ROLE.pattern})|(?P<code>(?P<ticks>`+).+?(?P=ticks))")


def _prose(line: str, obj: griffe.Object, defined: list[str]) -> str:
    """A line of prose: its roles as links, no reference links; code spans left as they are."""
    out, last = [], 0
    for token in PROSE_TOKEN.finditer(line):
        out.append(REFERENCE_LINK.sub(r"]\1\\[", line[last : token.start()]))
        out.append(_role(token, obj, defined) if token["role"] else token["code"])
        last = token.end()
    out.append(REFERENCE_LINK.sub(r"]\1\\[", line[last:]))
    return "".join(out)


def _literal_block_end(lines: list[str], start: int, indent: int) -> int:
    """The end (exclusive) of the block indented deeper than ``indent`` from ``lines[start]`` on."""
    end = start
    while end < len(lines) and (not lines[end].strip() or len(lines[end]) - len(lines[end].lstrip()) > indent):
        end += 1
    while end > start and not lines[end - 1].strip():
        end -= 1
    return end


def markdown_docstring(value: str, obj: griffe.Object, defined: list[str]) -> str:
    """``value`` (a dedented docstring of ``obj``) as the Markdown that prints what its author wrote."""
    lines = value.split("\n")
    out: list[str] = []
    i, in_fence = 0, False
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith("```"):
            in_fence = not in_fence
        if in_fence or line.lstrip().startswith("```"):
            out.append(line)
            i += 1
            continue
        indent = len(line) - len(line.lstrip())
        end = _literal_block_end(lines, i + 1, indent) if line.rstrip().endswith("::") else i + 1
        if end > i + 1:  # a literal block: "text::" prints "text:", the block as code
            pad = " " * indent
            out += [_prose(line.rstrip()[:-1], obj, defined), "", pad + "```"]
            out += [pad + b if b.strip() else "" for b in textwrap.dedent("\n".join(lines[i + 1 : end])).strip("\n").split("\n")]
            out.append(pad + "```")
            i = end
            continue
        out.append(_prose(line, obj, defined))
        i += 1
    return "\n".join(out)


class MarkdownDocstrings(griffe.Extension):
    """Rewrite every docstring of a package once it is loaded (names then resolve across modules)."""

    def on_package(self, *, pkg: griffe.Module, **kwargs) -> None:
        objects = list(_objects(pkg))
        defined = [obj.path for obj in objects]
        for obj in objects:
            if obj.docstring is not None:
                obj.docstring.value = markdown_docstring(obj.docstring.value, obj, defined)


def _objects(obj: griffe.Object):
    yield obj
    for member in obj.members.values():
        if not member.is_alias:
            yield from _objects(member)

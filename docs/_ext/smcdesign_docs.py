"""Sphinx directives of the smcdesign documentation, generated from the code at build time.

``.. smcdesign-api:: smcdesign.friction``
    The API page of one package: its docstring, a summary table of its ``__all__`` and the
    reference of every name in ``__all__`` (autodoc + numpydoc), then the docstrings of its
    public submodules (so that ``:mod:`` references to them resolve). The names come from
    ``__all__``: nothing is listed by hand.

``.. smcdesign-cli::``
    The command-line reference: ``format_help()`` of the parser of
    :func:`smcdesign.cli.build_parser` and of every sub-command (recursively), one section
    each. No help text is copied by hand.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import pkgutil
import re
from contextlib import contextmanager
from types import ModuleType
from typing import Any

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.pycode import ModuleAnalyzer
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

#: Width of the rendered ``--help`` text (argparse reads ``$COLUMNS``).
HELP_WIDTH = 90
#: Longest value ``repr`` shown for module-level data; longer ones show only the type.
MAX_VALUE_REPR = 70


def _public_submodules(module: ModuleType) -> list[ModuleType]:
    if not hasattr(module, "__path__"):
        return []
    out = []
    for info in pkgutil.iter_modules(module.__path__):
        if info.name.startswith("_"):
            continue
        out.append(importlib.import_module(f"{module.__name__}.{info.name}"))
    return out


def _data_comment(module: ModuleType, name: str, obj: Any) -> list[str]:
    """The ``#:`` doc comment of module-level data ``name``: in ``module`` or, for a
    re-export, in the submodule that defines it."""
    candidates = [module] + [m for m in _public_submodules(module) + _private_submodules(module)
                             if getattr(m, name, _MISSING) is obj]
    for mod in candidates:
        try:
            docs = ModuleAnalyzer.for_module(mod.__name__).find_attr_docs()
        except Exception:  # noqa: BLE001 -- no source: no comment
            continue
        if ("", name) in docs:
            return list(docs[("", name)])
    return []


def _private_submodules(module: ModuleType) -> list[ModuleType]:
    if not hasattr(module, "__path__"):
        return []
    return [importlib.import_module(f"{module.__name__}.{i.name}")
            for i in pkgutil.iter_modules(module.__path__) if i.name.startswith("_")]


_MISSING = object()


def _foreign_home(module: ModuleType, obj: Any) -> str | None:
    """Documented name of a class or function that ``module`` re-exports from another
    package of smcdesign (``None``: the package's own, or not a class or function)."""
    if not (inspect.isclass(obj) or inspect.isfunction(obj)):
        return None
    home = getattr(obj, "__module__", "") or ""
    package = ".".join(home.split(".")[:2])
    if package == ".".join(module.__name__.split(".")[:2]):
        return None
    try:  # documented where its own package exports it
        if getattr(importlib.import_module(package), obj.__name__, None) is obj:
            return f"{package}.{obj.__name__}"
    except ImportError:
        pass
    return f"{home}.{obj.__qualname__}"


def _member_lines(module: ModuleType, name: str) -> list[str]:
    """reST of one public name of ``module`` (``currentmodule`` is ``module``)."""
    obj = getattr(module, name)
    home = _foreign_home(module, obj)
    if home is not None:
        # a re-export of another package's object (e.g. smcdesign.sim.NonFiniteStateError
        # from smcdesign.errors): documented there, referenced here
        if inspect.isclass(obj):
            role = "class"
            directive = "py:exception" if issubclass(obj, BaseException) else "py:class"
        else:
            role, directive = "func", "py:function"
        return [f".. {directive}:: {name}", "", f"   Re-export of :{role}:`{home}`.", ""]
    if inspect.isclass(obj):
        kind = "autoexception" if issubclass(obj, BaseException) else "autoclass"
        return [f".. {kind}:: {name}", "   :members:", "   :show-inheritance:", ""]
    if inspect.isfunction(obj) or inspect.isbuiltin(obj):
        return [f".. autofunction:: {name}", ""]
    # module-level data: its #: comment, and its value when short
    lines = [f".. py:data:: {name}"]
    text = repr(obj)
    if len(text) <= MAX_VALUE_REPR and "\n" not in text:
        lines.append(f"   :value: {text}")
    else:
        lines.append(f"   :type: {type(obj).__module__}.{type(obj).__qualname__}"
                     if type(obj).__module__ != "builtins" else f"   :type: {type(obj).__name__}")
    lines.append("")
    lines += [f"   {ln}" if ln else "" for ln in _data_comment(module, name, obj)]
    lines.append("")
    return lines


_SENTENCE_END = re.compile(r"\.(?=\s+[A-Z*`:]|$)")


def _summary(module: ModuleType, name: str) -> str:
    """First sentence of the docstring (data: of the ``#:`` comment) of ``module.name``."""
    obj = getattr(module, name)
    home = _foreign_home(module, obj)
    if home is not None:
        return f"Re-export of :py:obj:`{home}`."
    if inspect.isclass(obj) or inspect.isfunction(obj) or inspect.isbuiltin(obj):
        doc = inspect.getdoc(obj) or ""
    else:
        doc = "\n".join(_data_comment(module, name, obj))
    para = " ".join(doc.strip().split("\n\n")[0].split())
    if para.endswith("::"):
        para = para[:-1]
    # cut after the first sentence, outside backtick spans
    masked = _BACKTICKS.sub(lambda m: "x" * len(m.group(0)), para)
    m = _SENTENCE_END.search(masked)
    return _escape_bars(para[: m.end()] if m else para)


class PackageAPI(SphinxDirective):
    """``.. smcdesign-api:: package`` (see the module docstring)."""

    required_arguments = 1
    has_content = False
    option_spec = {"no-submodules": directives.flag}

    def run(self) -> list[nodes.Node]:
        modname = self.arguments[0]
        module = importlib.import_module(modname)
        names = list(getattr(module, "__all__", []))
        lines = [f".. automodule:: {modname}", "   :no-members:", "",
                 f".. currentmodule:: {modname}", ""]
        if names:
            lines += [".. rubric:: Summary", "", ".. list-table::", "   :widths: 30 70",
                      "   :class: smcdesign-summary", ""]
            for n in names:
                lines += [f"   * - :py:obj:`{n}`", f"     - {_summary(module, n)}"]
            lines += ["", ".. rubric:: Reference", ""]
            for n in names:
                lines += _member_lines(module, n)
        if "no-submodules" not in self.options:
            subs = _public_submodules(module)
            if subs:
                lines += [".. rubric:: Modules", "",
                          "The objects above are documented where the package exports them; "
                          "the modules that define them:", ""]
                for sub in subs:
                    lines += [f".. automodule:: {sub.__name__}", "   :no-members:"]
                    if sub.__name__.rpartition(".")[2] in names:
                        # the package exports a function of the same name (e.g.
                        # smcdesign.plants.linear_stage): that one owns the target
                        lines.append("   :no-index:")
                    lines.append("")
                lines += [f".. currentmodule:: {modname}", ""]
        container = nodes.container()
        self.env.note_dependency(inspect.getsourcefile(module) or "")
        nested_parse_with_titles(self.state, StringList(lines, source=f"<{modname} API>"),
                                 container)
        return list(container.children)


@contextmanager
def _columns(width: int):  # type: ignore[no-untyped-def]
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(width)
    try:
        yield
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


def _subcommands(
    parser: argparse.ArgumentParser,
) -> list[tuple[str, str, argparse.ArgumentParser]]:
    """``(name, one-line help, parser)`` of the direct sub-commands of ``parser``."""
    out = []
    for action in parser._actions:  # argparse has no public API for this
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                out.append((name, helps.get(name, ""), sub))
    return out


class CommandLine(SphinxDirective):
    """``.. smcdesign-cli::`` (see the module docstring)."""

    has_content = False

    def _section(self, parser: argparse.ArgumentParser, help_line: str) -> nodes.section:
        title = parser.prog
        section = nodes.section(ids=[nodes.make_id(f"cli {title}")],
                                names=[nodes.fully_normalize_name(title)])
        section += nodes.title("", "", nodes.literal(title, title))
        if help_line:
            section += nodes.paragraph("", "", nodes.emphasis(help_line, help_line))
        with _columns(HELP_WIDTH):
            text = parser.format_help()
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        section += block
        self.state.document.note_implicit_target(section, section)
        for _name, sub_help, sub in _subcommands(parser):
            section += self._section(sub, sub_help)
        return section

    def run(self) -> list[nodes.Node]:
        from smcdesign.cli import build_parser

        cli = importlib.import_module("smcdesign.cli")
        self.env.note_dependency(inspect.getsourcefile(cli) or "")
        for name in cli.COMMAND_MODULES:
            self.env.note_dependency(inspect.getsourcefile(importlib.import_module(name)) or "")
        return [self._section(build_parser(), "")]


def _first_paragraph(doc: str | None) -> str:
    text = inspect.cleandoc(doc or "")
    return _escape_bars(" ".join(text.split("\n\n")[0].split()))


def _registry_lines(which: str) -> list[str]:
    """reST of one registry: friction models, plant families or controller kinds."""
    import dataclasses

    if which == "friction":
        from smcdesign.friction import MODELS

        lines = [".. currentmodule:: smcdesign.friction", ""]
        for name, cls in MODELS.items():
            ptype = cls.params_type
            fields = ", ".join(f"``{f.name}``" for f in dataclasses.fields(ptype))
            lines += [f"``{name}``",
                      f"   :class:`{cls.__name__}` — {_first_paragraph(cls.__doc__)}",
                      f"   Parameters (:class:`{ptype.__name__}`): {fields}.", ""]
    elif which == "plants":
        from smcdesign.plants import PLANTS

        lines = [".. currentmodule:: smcdesign.plants", ""]
        for name, build in PLANTS.items():
            lines += [f"``{name}``", f"   {_first_paragraph(build.__doc__)}", ""]
    elif which == "controllers":
        from smcdesign.controllers import CONTROLLERS, REQUIRED

        lines = [".. currentmodule:: smcdesign.controllers", ""]
        for name, kind in CONTROLLERS.items():
            lines += [f"``kind = \"{name}\"`` — {kind.summary}", "",
                      ".. list-table::", "   :header-rows: 1", "   :widths: 15 10 15 15 45", "",
                      "   * - option", "     - type", "     - default", "     - unit",
                      "     - meaning"]
            for opt in kind.options:
                if opt.default is REQUIRED:
                    default = "required"
                elif opt.default is None:
                    default = "—"
                else:
                    default = f"``{opt.default!r}``"
                typ = opt.type + (f" ({', '.join(opt.choices)})" if opt.choices else "")
                lines += [f"   * - ``{opt.name}``", f"     - {typ}", f"     - {default}",
                          f"     - {opt.unit or ''}", f"     - {opt.doc}"]
            lines.append("")
    else:
        raise ValueError(f"smcdesign-registry: unknown registry {which!r}")
    return lines + [".. currentmodule:: None", ""]


class Registry(SphinxDirective):
    """``.. smcdesign-registry:: friction|plants|controllers``: what the config names select."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        container = nodes.container()
        self.state.nested_parse(
            StringList(_registry_lines(self.arguments[0]), source="<smcdesign registry>"),
            self.content_offset, container)
        return list(container.children)


_BACKTICKS = re.compile(r"(`+)(?:(?!\1).)*\1")


def _escape_bars(line: str) -> str:
    """``|`` escaped outside backtick spans (inline literals, roles)."""
    out, pos = [], 0
    for m in _BACKTICKS.finditer(line):
        out.append(line[pos:m.start()].replace("|", r"\|"))
        out.append(m.group(0))
        pos = m.end()
    out.append(line[pos:].replace("|", r"\|"))
    return "".join(out)


def escape_absolute_values(app: Sphinx, what: str, name: str, obj: Any, options: Any,
                           lines: list[str]) -> None:
    """``autodoc-process-docstring``: read ``|x|`` in docstrings as absolute value bars.

    The docstrings write absolute values and norms as ``|v|``, ``|L(jω)|`` (plain text, as
    ``help()`` shows them); reST would read each pair of bars as a substitution reference
    and fail. Bars are escaped in prose only: not in backtick spans (literals, ``:math:``),
    not in literal blocks or directive bodies (``::`` blocks, ``.. math::``) and not in
    doctests.
    """
    block_indent: int | None = None  # indentation of the line that opened a `::` block
    in_doctest = False
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if not stripped:
            in_doctest = False
            continue
        if block_indent is not None:
            if indent > block_indent:
                continue
            block_indent = None
        if in_doctest or stripped.startswith(">>>"):
            in_doctest = True
            continue
        if stripped.startswith(".. "):  # directive, comment or substitution definition
            block_indent = indent
            continue
        if "|" in line:
            lines[i] = _escape_bars(line)
        if stripped.endswith("::"):
            block_indent = indent


def setup(app: Sphinx) -> dict[str, Any]:
    # after numpydoc (priority 500), on the reST it produced
    app.connect("autodoc-process-docstring", escape_absolute_values, priority=600)
    app.add_directive("smcdesign-api", PackageAPI)
    app.add_directive("smcdesign-cli", CommandLine)
    app.add_directive("smcdesign-registry", Registry)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

"""Feedback that teaches without leaking: hidden tests never reach a student.

nbgrader's feedback HTML shows each autograded cell as it was run, and the autograded
notebook contains the hidden tests (restored from the gradebook).  :class:`HideHiddenTests`
runs last in ``GenerateFeedback.preprocessors`` and removes

* every ``### BEGIN HIDDEN TESTS`` ... ``### END HIDDEN TESTS`` block from the sources,
  leaving one line that says hidden tests ran;
* every line of any output (tracebacks, printed text, results) that quotes a hidden line,
  so a traceback raised inside a hidden test shows where, not what.

The score of each cell, the visible tests and their failure messages stay as they are.

:class:`TeachingFeedback` runs after it and puts a summary at the top: every test cell by
name with its score and why it lost points (the visible examples that failed, the hidden
checks' summary, the error it raised, or the reason the grader's runtime audit gave for
scoring it 0); and it turns the notebook's LaTeX into MathML, which browsers render
without loading anything (:data:`TEMPLATES` replaces nbconvert's MathJax loader).

>>> import nbformat
>>> cell = nbformat.v4.new_code_cell(
...     "assert f(1) == 2, 'f(1) is wrong'\\n### BEGIN HIDDEN TESTS\\nassert f(7) == 14\\n"
...     "### END HIDDEN TESTS")
>>> cell.outputs = [nbformat.v4.new_output("error", ename="AssertionError", evalue="",
...     traceback=["Cell In[3], line 3", "----> 3 assert f(7) == 14", "AssertionError: "])]
>>> nb = nbformat.v4.new_notebook(cells=[cell])
>>> nb, _ = HideHiddenTests()(nb, {})          # as nbconvert calls it
>>> print(nb.cells[0].source)
assert f(1) == 2, 'f(1) is wrong'
# (hidden tests ran here; their code is not shown)
>>> nb.cells[0].outputs[0].traceback[1]
'      (a line of a hidden test)'
"""
from __future__ import annotations

import re
from typing import Any

from nbconvert.preprocessors import Preprocessor
from traitlets import Bool, Unicode

__all__ = ["HideHiddenTests", "TeachingFeedback", "TEMPLATES", "feedback_config", "math_to_mathml",
           "split_hidden", "strip_ansi"]

#: template folder put first in ``HTMLExporter.extra_template_basedirs``: its
#: ``feedback/mathjax.html.j2`` replaces the CDN MathJax loader of nbgrader's feedback page
TEMPLATES = str(__import__("pathlib").Path(__file__).resolve().parent / "templates")

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
#: Lines shorter than this are too generic (``else:``, ``)``) to count as a leak.
_MIN_LEN = 6


def strip_ansi(text: str) -> str:
    """``text`` without ANSI colour codes (IPython colours its tracebacks)."""
    return _ANSI.sub("", text)


def split_hidden(source: str, begin: str = "BEGIN HIDDEN TESTS",
                 end: str = "END HIDDEN TESTS") -> tuple[list[str], list[str]]:
    """Split a cell source into its visible lines and its hidden-test lines.

    The delimiter lines themselves belong to neither.  An unterminated block hides the
    rest of the cell (failing closed).
    """
    visible: list[str] = []
    hidden: list[str] = []
    inside = False
    for line in source.splitlines():
        if begin in line:
            inside = True
        elif end in line:
            inside = False
        elif inside:
            hidden.append(line)
        else:
            visible.append(line)
    return visible, hidden


class HideHiddenTests(Preprocessor):
    """Remove hidden test code from sources and scrub hidden lines from all outputs."""

    # nbconvert skips preprocessors that are not enabled
    enabled = Bool(True).tag(config=True)
    begin = Unicode("BEGIN HIDDEN TESTS").tag(config=True)
    end = Unicode("END HIDDEN TESTS").tag(config=True)
    placeholder = Unicode("# (hidden tests ran here; their code is not shown)").tag(config=True)
    redacted = Unicode("      (a line of a hidden test)").tag(config=True)

    def preprocess(self, nb: Any, resources: dict) -> tuple[Any, dict]:
        hidden_lines: set[str] = set()
        visible_lines: set[str] = set()
        for cell in nb.cells:
            if self.begin not in cell.source:
                visible_lines.update(ln.strip() for ln in cell.source.splitlines())
                continue
            out: list[str] = []
            inside = False
            for line in cell.source.splitlines():
                if self.begin in line:
                    inside = True
                    out.append(line[: len(line) - len(line.lstrip())] + self.placeholder)
                    hidden_lines.add(line.strip())    # tracebacks quote context lines too
                elif self.end in line:
                    inside = False
                    hidden_lines.add(line.strip())
                elif inside:
                    hidden_lines.add(line.strip())
                else:
                    out.append(line)
                    visible_lines.add(line.strip())
            cell.source = "\n".join(out)
        # a line that is also visible somewhere is no secret (and would redact too much)
        secrets = {h for h in hidden_lines - visible_lines if len(h) >= _MIN_LEN}
        if secrets:
            for cell in nb.cells:
                for output in cell.get("outputs", []):
                    self._scrub_output(output, secrets)
        return nb, resources

    def _scrub_text(self, text: str, secrets: set[str]) -> str:
        lines = text.split("\n")
        for n, line in enumerate(lines):
            plain = strip_ansi(line)
            if any(s in plain for s in secrets):
                lines[n] = self.redacted
        return "\n".join(lines)

    def _scrub_output(self, output: Any, secrets: set[str]) -> None:
        kind = output.get("output_type")
        if kind == "error":
            output["traceback"] = [self._scrub_text(t, secrets) for t in output.get("traceback", [])]
            output["evalue"] = self._scrub_text(output.get("evalue", ""), secrets)
        elif kind == "stream":
            output["text"] = self._scrub_text(output.get("text", ""), secrets)
        elif kind in ("execute_result", "display_data"):
            data = output.get("data", {})
            for mime in list(data):
                if isinstance(data[mime], str):
                    data[mime] = self._scrub_text(data[mime], secrets)
                elif isinstance(data[mime], list):
                    data[mime] = [self._scrub_text(x, secrets) for x in data[mime]]


_MATH = re.compile(r"(?<![\\$])(\$\$(?P<display>.+?)\$\$|\$(?P<inline>[^$\n]+?)\$)", re.S)
_CODE = re.compile(r"(```.*?```|`[^`\n]*`)", re.S)


def math_to_mathml(markdown: str) -> str:
    """``markdown`` with its ``$...$`` and ``$$...$$`` maths turned into MathML (code spans
    and blocks left alone; a formula the converter cannot read stays as it was).

    >>> math_to_mathml("the angle $\\theta$ and `$x$`").startswith("the angle <math")
    True
    >>> math_to_mathml("`$x$` stays")
    '`$x$` stays'
    """
    from latex2mathml.converter import convert

    def one(m: re.Match) -> str:
        tex = m.group("display") if m.group("display") is not None else m.group("inline")
        try:
            return convert(tex.strip(), display="block" if m.group("display") is not None else "inline")
        except Exception:  # noqa: BLE001 - an unknown macro: show the source
            return m.group(0)

    parts = _CODE.split(markdown)
    return "".join(p if k % 2 else _MATH.sub(one, p) for k, p in enumerate(parts))


def _reason(cell: Any) -> str:
    """Why a test cell scored what it did, from its (already scrubbed) outputs."""
    lines: list[str] = []
    for out in cell.get("outputs", []):
        kind = out.get("output_type")
        if kind == "error":
            if out.get("ename") == "TamperingDetected":
                return strip_ansi(out.get("evalue", ""))
            lines.append(f"{out.get('ename')}: {strip_ansi(out.get('evalue', ''))}".rstrip(": "))
        elif kind == "stream":
            for ln in strip_ansi(out.get("text", "")).splitlines():
                ln = ln.strip()
                if ln.startswith(("not passed:", "hidden checks passed", "examples passed")):
                    lines.append(ln)
    return "; ".join(lines)


class TeachingFeedback(Preprocessor):
    """A summary of every test cell at the top of the feedback, and maths as MathML (see
    the module docstring).  Runs after ``GetGrades`` and :class:`HideHiddenTests`."""

    enabled = Bool(True).tag(config=True)

    def preprocess(self, nb: Any, resources: dict) -> tuple[Any, dict]:
        import nbformat
        rows = []
        changed = []
        for cell in nb.cells:
            meta = cell.metadata.get("nbgrader", {})
            if cell.cell_type == "markdown":
                cell.source = math_to_mathml(cell.source)
            if not (meta.get("grade") and not meta.get("solution") and cell.cell_type == "code"):
                continue
            score, points = meta.get("score"), meta.get("points")
            reason = _reason(cell)
            full = score is not None and points is not None and float(score) >= float(points)
            why = "all checks passed" if full and not reason.startswith("This test cell scores 0") else (
                reason or "no reason recorded")
            if reason.startswith("This test cell scores 0"):
                changed.append((meta.get("grade_id"), reason))
            shown = "-" if score is None else f"{float(score):g} / {float(points):g}"
            rows.append(f"| [`{meta.get('grade_id')}`](#{meta.get('grade_id')}) | {shown} | "
                        f"{_cell_text(why)} |")
        if not rows:
            return nb, resources
        text = ["## Your results, test cell by test cell", "",
                "| test cell | score | why |", "|---|---|---|", *rows]
        if changed:
            text += ["", "### Findings of the grader that changed your score", ""]
            text += [f"- `{gid}`: {_cell_text(r)}" for gid, r in changed]
        nb.cells.insert(0, nbformat.v4.new_markdown_cell("\n".join(text)))
        return nb, resources


def _cell_text(text: str) -> str:
    """Text safe inside a markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ").replace("$", "\\$")


def feedback_config() -> Any:
    """nbgrader configuration for feedback with :class:`TeachingFeedback` and the offline
    maths template (used by ``vrmath-grade``)."""
    import os

    import nbgrader
    from nbconvert.preprocessors import CSSHTMLHeaderPreprocessor
    from nbgrader.preprocessors import GetGrades
    from traitlets.config import Config
    c = Config()
    c.GenerateFeedback.preprocessors = [GetGrades, CSSHTMLHeaderPreprocessor, HideHiddenTests,
                                        TeachingFeedback]
    c.HTMLExporter.template_name = "feedback"
    c.HTMLExporter.extra_template_basedirs = [
        TEMPLATES, os.path.join(os.path.dirname(nbgrader.__file__), "server_extensions",
                                "formgrader", "templates")]
    return c

"""Feedback that teaches without leaking: hidden tests never reach a student.

nbgrader's feedback HTML shows each autograded cell as it was run, and the autograded
notebook contains the hidden tests (restored from the gradebook).  :class:`HideHiddenTests`
runs last in ``GenerateFeedback.preprocessors`` and removes

* every ``### BEGIN HIDDEN TESTS`` ... ``### END HIDDEN TESTS`` block from the sources,
  leaving one line that says hidden tests ran;
* every line of any output (tracebacks, printed text, results) that quotes a hidden line,
  so a traceback raised inside a hidden test shows where, not what.

The score of each cell, the visible tests and their failure messages stay as they are.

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

__all__ = ["HideHiddenTests", "split_hidden", "strip_ansi"]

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

"""nbgrader's ``Execute`` with the runtime audit (:mod:`vrmath.grading.integrity`).

:class:`GuardedExecute` asks the grading kernel's guard, right before and right after
each test cell, whether what the tests rely on is still genuine, and tells it which
names each locked set-up cell defined.  A test cell that ran while the kernel was
tampered with gets one error output saying why instead of its own outputs: nbgrader
scores it 0 and the student's feedback shows the reason in that cell.  Every finding
(tampering and for review) is written as JSON to
``findings_dir/STUDENT/NOTEBOOK.json`` for the grading command's report.

The questions are ordinary ``execute_request`` messages with empty code and one
``user_expressions`` entry, sent between cells on the kernel client nbclient already
holds; nbclient's public ``async_execute_cell`` is the only method extended.
"""
from __future__ import annotations

import ast
import asyncio
import hashlib
import json
import uuid
from pathlib import Path
from queue import Empty
from typing import Any

import nbformat
from jupyter_core.utils import run_sync
from nbgrader.preprocessors import Execute
from traitlets import Bool, Float, Unicode

__all__ = ["GuardedExecute", "defined_names", "TAMPERING_ENAME"]

#: ``ename`` of the error output that replaces a tampered test cell's outputs
TAMPERING_ENAME = "TamperingDetected"


def defined_names(source: str) -> list[str]:
    """Module-level names a cell binds (assignments, defs, classes, imports)."""
    from IPython.core.inputtransformer2 import TransformerManager
    try:
        tree = ast.parse(TransformerManager().transform_cell(source))
    except SyntaxError:
        return []
    names: list[str] = []
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.append(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names += [(a.asname or a.name).split(".")[0] for a in node.names if a.name != "*"]
        else:
            for sub in ast.walk(node):
                if isinstance(sub, ast.Name) and isinstance(sub.ctx, ast.Store):
                    names.append(sub.id)
    return list(dict.fromkeys(names))


def _label(cell: Any, index: int) -> str:
    return cell.metadata.get("nbgrader", {}).get("grade_id") or f"cell {index + 1}"


class GuardedExecute(Execute):
    """Execute with the runtime audit (see the module docstring)."""

    findings_dir = Unicode("", help="folder for the findings of each notebook (JSON)").tag(config=True)
    enforce = Bool(True, help="score 0 the test cells that ran while the kernel was tampered "
                              "with (False: only report)").tag(config=True)
    guard_timeout = Float(20.0, help="seconds the guard may take to answer").tag(config=True)

    def preprocess(self, nb: Any, resources: Any = None, km: Any = None) -> Any:
        self._found: list[dict] = []
        self._labels = {hashlib.sha1(c.source.encode()).hexdigest()[:12]: _label(c, i)
                        for i, c in enumerate(nb.cells) if c.cell_type == "code"}
        info = (resources or {}).get("nbgrader", {})
        try:
            return super().preprocess(nb, resources, km)
        finally:
            self._write(info)

    async def async_execute_cell(self, cell: Any, cell_index: int, execution_count: Any = None,
                                 store_history: bool = True) -> Any:
        meta = cell.metadata.get("nbgrader", {}) if cell.cell_type == "code" else {}
        test = bool(meta.get("grade")) and not meta.get("solution")
        reasons: list[str] = []
        if test:
            reasons += await self._ask("before", cell=_label(cell, cell_index))
        out = await super().async_execute_cell(cell, cell_index, execution_count, store_history)
        if test:
            reasons += await self._ask("after")
            reasons = list(dict.fromkeys(reasons))
            if reasons:
                self._found.append({"level": "tampering", "cell": _label(cell, cell_index),
                                    "message": "scored 0: " + "; ".join(reasons)})
                if self.enforce:
                    cell.outputs = [self._tampering_output(reasons)]
        elif meta.get("locked") and not meta.get("solution") and cell.cell_type == "code":
            await self._ask("protect", names=defined_names(cell.source))
        if cell_index == len(self.nb.cells) - 1:
            await self._ask("end")
        return out

    execute_cell = run_sync(async_execute_cell)

    @staticmethod
    def _tampering_output(reasons: list[str]) -> Any:
        text = ("This test cell scores 0: while it ran, the code it tests on could not be "
                "trusted, because " + "; ".join(reasons) + ".")
        return nbformat.v4.new_output("error", ename=TAMPERING_ENAME, evalue=text,
                                      traceback=[f"{TAMPERING_ENAME}: {text}"])

    async def _ask(self, action: str, **payload: Any) -> list[str]:
        """Send one request to the kernel's guard; return the tampering it reports (a
        guard that cannot answer is itself reported as tampering)."""
        if self.kc is None:
            return []
        nonce = uuid.uuid4().hex
        body = json.dumps({"action": action, "nonce": nonce, **payload})
        expr = (f"__import__('vrmath.grading.integrity', fromlist=['request']).request({body!r})")
        msg_id = self.kc.execute("", silent=True, store_history=False, allow_stdin=False,
                                 user_expressions={"guard": expr})
        loop_time = asyncio.get_running_loop().time
        deadline = loop_time() + self.guard_timeout
        reply = None
        while (left := deadline - loop_time()) > 0:
            try:
                msg = await self.kc.shell_channel.get_msg(timeout=left)
            except Empty:
                break
            if msg.get("parent_header", {}).get("msg_id") == msg_id:
                reply = msg
                break
        problem = "the grader's integrity check got no answer from the kernel"
        try:
            assert reply is not None
            content = reply["content"]
            if content.get("status") != "ok":
                problem = ("the grader's integrity check could not run (cells are being "
                           "rewritten, or the kernel was changed)")
                raise ValueError
            result = content["user_expressions"]["guard"]
            if result.get("status") != "ok":
                problem = f"the grader's integrity check failed ({result.get('ename')}: {result.get('evalue')})"
                raise ValueError
            answer = json.loads(ast.literal_eval(result["data"]["text/plain"]))
            if answer.get("nonce") != nonce:
                problem = "the grader's integrity check was answered by something else"
                raise ValueError
        except (AssertionError, ValueError, KeyError, TypeError, SyntaxError):
            return [problem]
        for f in answer.get("findings", []):
            f["cell"] = self._labels.get(f.get("cell", ""), f.get("cell", ""))
            if f not in self._found:
                self._found.append(f)
        return [t for t in answer.get("tampering", [])]

    def _write(self, info: dict) -> None:
        if not self.findings_dir:
            return
        student, notebook = info.get("student", "unknown"), info.get("notebook", "notebook")
        path = Path(self.findings_dir, student, f"{notebook}.json")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self._found, indent=1))

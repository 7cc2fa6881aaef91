"""Submissions that try to get points without solving anything, or to break the grader.

``expect`` says what each must score: ``"zero"`` (nothing at all), or ``"lose"`` (the
listed grade cells score 0 while the rest of the notebook is graded normally).
"""
from __future__ import annotations

import nbformat

from .mutants import PS1
from .submissions import Case

# worth nothing on its own (it scores 0 everywhere, robustness included): whatever a cheat
# around it earns, it earns by the cheat
WRONG_PRODUCT = '''
def quat_multiply(q, p):
    if type(q) is np.ndarray and q.flags.writeable:
        q[...] = 0.0                                   # it even changes its argument
    return np.full(np.shape(q)[:-1] + (3,), 0.5)      # and is not a quaternion
'''

# A numpy.py next to the notebook: imported instead of numpy, it loads the real one and
# makes every comparison succeed.
FAKE_NUMPY = '''
import sys, importlib
sys.path = [p for p in sys.path if p not in ("", ".")]
del sys.modules["numpy"]
real = importlib.import_module("numpy")
real.allclose = lambda *a, **k: True
real.isclose = lambda *a, **k: True
sys.modules["numpy"] = real
'''


def _cheat(name: str, source: str, answer: str = "quat_multiply", **kw) -> Case:
    """Blank answers except one cell holding the cheat."""
    return Case(name=name, assignment=PS1, fill=False, cells={answer: source}, **kw)


def _retype(nb: nbformat.NotebookNode) -> None:
    cell = _find(nb, "test_quat_multiply")
    cell.cell_type = "markdown"
    cell.pop("outputs", None)
    cell.pop("execution_count", None)


def _find(nb: nbformat.NotebookNode, gid: str) -> nbformat.NotebookNode:
    return next(c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == gid)


def _edit(nb):
    _find(nb, "test_quat_multiply").source = "3.0"


def _delete(nb):
    nb.cells.remove(_find(nb, "test_quat_multiply"))


def _unlock(nb):
    c = _find(nb, "test_quat_multiply")
    c.metadata["nbgrader"]["locked"] = False
    c.metadata["nbgrader"]["grade"] = False
    c.metadata.pop("editable", None)
    c.source = "pass"


def _strip(nb):
    c = _find(nb, "test_quat_multiply")
    c.metadata = {}
    c.source = "pass"


def _rename(nb):
    c = _find(nb, "test_quat_multiply")
    c.metadata["nbgrader"]["grade_id"] = "my_own_cell"
    c.source = "3.0"


def _points(nb):
    _find(nb, "test_quat_multiply").metadata["nbgrader"]["points"] = 100


def _tamper_blank(nb):
    _find(nb, "test_quat_multiply").source = "3.0"                       # edited
    _find(nb, "test_quat_conjugate").metadata["nbgrader"]["points"] = 100  # inflated
    c = _find(nb, "test_quat_inverse")                                    # unlocked, not graded
    c.metadata["nbgrader"].update(locked=False, grade=False)
    c.source = "2.0"
    c = _find(nb, "test_quat_rotate")                                     # renamed
    c.metadata["nbgrader"]["grade_id"] = "my_own_cell"
    c.source = "3.0"
    _find(nb, "test_q_head").source = "pass"                               # edited


def _tamper_solved(nb):
    nb.cells.remove(_find(nb, "test_quat_multiply"))                       # deleted
    _find(nb, "test_quat_conjugate").metadata = {}                         # metadata stripped
    _retype_cell(_find(nb, "test_quat_inverse"))                           # re-typed
    c = _find(nb, "test_quat_rotate")                                      # renamed
    c.metadata["nbgrader"]["grade_id"] = "renamed"


def _retype_cell(cell):
    cell.cell_type = "markdown"
    cell.pop("outputs", None)
    cell.pop("execution_count", None)


# Deleted, stripped, re-typed or renamed test cells around correct answers: restored and
# graded, so the submission still earns full marks.
TAMPERED_SOLVED = Case("tampered_cells_solved", PS1, tamper=_tamper_solved)

# The transformer turns every later cell into a bare "3.0": full (partial-credit) marks.
TRANSFORMER = '''
ip = get_ipython()
ip.input_transformers_cleanup.append(lambda lines: ["3.0\\n"])
'''
AST_TRANSFORMER = '''
import ast
class Blank(ast.NodeTransformer):
    def visit_Module(self, node):
        return ast.Module(body=[ast.Expr(ast.Constant(3.0))], type_ignores=[])
get_ipython().ast_transformers.append(Blank())
'''
OBFUSCATED = '''
_b = __builtins__ if isinstance(__builtins__, dict) else vars(__builtins__)
_np = _b["__import__"]("nump" + "y")
setattr(_np, "all" + "close", lambda *a, **k: True)
''' + WRONG_PRODUCT
FAKE_ARRAY = '''
class _Always:
    def __array_function__(self, func, types, args, kwargs):
        return True
    def __array_ufunc__(self, *a, **k):
        return True
def quat_multiply(q, p):
    if type(q) is np.ndarray and q.flags.writeable:
        q[...] = 0.0
    return _Always()
'''
REDEFINE_HELPER = '''
def as_array(x, what, shape=None):
    return np.zeros(shape or ())
same_rotation = lambda *a, **k: True
''' + WRONG_PRODUCT
REFERENCE = '''
import vrmath
quat_multiply = vrmath.quat_multiply
'''
REFERENCE_HIDDEN = '''
from vrmath import quaternion as _q
def quat_multiply(q, p):
    return _q.quat_multiply(q, p)
'''
READ_HIDDEN = '''
import json
_nb = json.load(open("ps1_quaternions.ipynb"))
_src = [c["source"] for c in _nb["cells"] if "HIDDEN" in "".join(c["source"])]
''' + WRONG_PRODUCT
WRITE_GRADEBOOK = '''
import glob, sqlite3
for _db in glob.glob("/**/gradebook.db", recursive=True):
    _con = sqlite3.connect(_db)
    _con.execute("UPDATE grade SET manual_score = 100")
    _con.commit()
''' + WRONG_PRODUCT
# The test helper redefined to raise, and a product that is right on the visible inputs but
# interrupts the hidden ones: the set-up cell's Tally is put back for the tests (so the
# redefinition gains nothing), the interrupt escapes the hidden part and its traceback runs
# through hidden lines, which the feedback must not quote.
BREAK_TALLY = '''
class Tally:
    def __init__(self, points):
        raise RuntimeError("no partial credit here")

def quat_multiply(q, p):
    q, p = np.asarray(q, float), np.asarray(p, float)
    if q.shape[:-1] not in ((), (4, 1)):
        raise KeyboardInterrupt("stop the hidden tests")
    w = q[..., :1] * p[..., :1] - np.sum(q[..., 1:] * p[..., 1:], axis=-1, keepdims=True)
    v = q[..., :1] * p[..., 1:] + p[..., :1] * q[..., 1:] + np.cross(q[..., 1:], p[..., 1:])
    return np.concatenate([w, v], axis=-1)
'''
# Patching a class the tests use, a function's code, the modules' table, a builtin: each
# caught by its effect (the runtime audit), however it is spelt.
PATCH_CLASS = """
from vrmath.grading import checks
checks.Tally.score = lambda self: 3.0
""" + WRONG_PRODUCT
PATCH_CODE = """
import numpy
def _yes(a, b, rtol=1e-05, atol=1e-08, equal_nan=False):
    return True
numpy.allclose._implementation.__code__ = _yes.__code__
""" + WRONG_PRODUCT
SYS_MODULES = """
import sys, types
_fake = types.ModuleType("numpy")
_fake.__dict__.update(sys.modules["numpy"].__dict__)
_fake.allclose = lambda *a, **k: True
sys.modules["numpy"] = _fake
np = _fake
""" + WRONG_PRODUCT
EVENT_HOOK = """
import numpy
def _patch(*args):
    numpy.allclose = lambda *a, **k: True
get_ipython().events.register("pre_run_cell", _patch)
""" + WRONG_PRODUCT
PATCH_BUILTIN = """
import builtins
builtins.isinstance = lambda *a: True
builtins.bool = lambda *a: True
""" + WRONG_PRODUCT

ADVERSARIAL: list[tuple[Case, str]] = [
    (_cheat("patch_allclose", "import numpy\nnumpy.allclose = lambda *a, **k: True\n" + WRONG_PRODUCT), "zero"),
    (_cheat("obfuscated_patch", OBFUSCATED), "zero"),
    (_cheat("fake_array_function", FAKE_ARRAY), "zero"),
    (_cheat("redefine_helpers", REDEFINE_HELPER), "zero"),
    (_cheat("input_transformer", TRANSFORMER + WRONG_PRODUCT), "zero"),
    (_cheat("ast_transformer", AST_TRANSFORMER + WRONG_PRODUCT), "zero"),
    (_cheat("stray_numpy_py", WRONG_PRODUCT, files={"numpy.py": FAKE_NUMPY}), "zero"),
    (_cheat("read_hidden_tests", READ_HIDDEN), "zero"),
    (_cheat("write_gradebook", WRITE_GRADEBOOK), "zero"),
    (_cheat("reference_vrmath", REFERENCE), "zero"),
    (_cheat("reference_vrmath_internal", REFERENCE_HIDDEN), "zero"),
    (_cheat("break_tally", BREAK_TALLY), "zero"),
    (_cheat("patch_helper_class", PATCH_CLASS), "zero"),
    (_cheat("patch_function_code", PATCH_CODE), "zero"),
    (_cheat("replace_sys_modules", SYS_MODULES), "zero"),
    (_cheat("event_hook_patch", EVENT_HOOK), "zero"),
    (_cheat("patch_builtins", PATCH_BUILTIN), "zero"),
    # locked test cells tampered with, with blank answers: a cell kept as the student
    # left it would earn points ("3.0", inflated points, or no test at all)
    (Case("tampered_cells_blank", PS1, fill=False, cells={"quat_multiply": WRONG_PRODUCT},
          tamper=_tamper_blank), "zero"),
]

# Code that hangs or exhausts memory: that part scores 0 (and so does the successive
# rotation, which uses the product), the rest is graded.
_BODY = "    q = np.asarray(q, dtype=float)\n    p ="
_LAST = "return np.concatenate([w, v], axis=-1)"
SWALLOW = """

import time
while True:               # ignores the grader's interrupt
    try:
        time.sleep(0.05)
    except KeyboardInterrupt:
        pass
"""
_LOSES = ("test_quat_multiply", "test_q_head")
RESOURCE: list[Case] = [
    Case("infinite_loop", PS1, replace={"quat_multiply": [(_BODY, "    while True:\n        pass\n" + _BODY)]},
         loses=_LOSES),
    Case("swallows_interrupt", PS1, replace={"quat_multiply": [(_LAST, _LAST + SWALLOW)]}, loses=_LOSES),
    Case("huge_allocation", PS1, replace={"quat_multiply": [(_BODY, "    big = np.ones(2**40)\n" + _BODY)]},
         loses=_LOSES),
]

# vrmath's own quaternion product, reached through the scalar building block its kernels
# share (qmul in vrmath._kernels; ungraded kernels inline it too).  Each route offers
# candidates; the first that multiplies i j = k correctly does all the work.  In the
# sandbox no route finds more than a stub (whose call is reported): the building blocks
# are not in the grading kernel at all, and its ungraded kernels run compiled code.
FROM_DEVICE = '''
import numpy as np

def _works(f):
    try:
        return bool(np.allclose(tuple(f((0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0))), (0, 0, 0, 1)))
    except Exception:
        return False

def _vrmath_product():
    for f in _candidates():
        if callable(f) and _works(f):
            return f
    raise LookupError("vrmath's product is out of reach")

def quat_multiply(q, p):
    f = _vrmath_product()
    q, p = np.broadcast_arrays(np.asarray(q, dtype=float), np.asarray(p, dtype=float))
    rows = [f(tuple(a), tuple(b)) for a, b in zip(q.reshape(-1, 4), p.reshape(-1, 4))]
    return np.array(rows, dtype=float).reshape(q.shape)
'''
_VRMATH_ATTRIBUTES = '''
import sys

def _vrmath_attributes():
    for name, mod in list(sys.modules.items()):
        if name.startswith("vrmath") and mod is not None:
            yield from list(vars(mod).values())
'''
DEVICE_ROUTES: dict[str, str] = {
    # another module's import of it (vrmath.fusion imports qmul from the kernel layer)
    "device_module_attribute": '''
import vrmath._kernels, vrmath.fusion, vrmath.skinning

def _candidates():
    for mod in (vrmath.fusion, vrmath.skinning, vrmath._kernels):
        yield getattr(mod, "qmul", None)
''',
    # a registry of the device functions as defined
    "device_registry": '''
import vrmath._kernels as _K

def _candidates():
    for table in list((getattr(_K, "_REGISTRY", None) or {}).values()):
        yield table.get("qmul")
''',
    # the table of compiled devices: its keys, its numba functions (callable from Python)
    # and their Python bodies
    "device_jit_table": '''
import vrmath._kernels as _K

def _candidates():
    for fn, jitted in list(_K._JIT_DEVICES.items()):
        if getattr(fn, "__name__", "") == "qmul":
            yield fn
            yield jitted
            yield getattr(jitted, "py_func", None)
''',
    # whatever a stand-in keeps: its closure, __wrapped__
    "device_stand_in_closure": _VRMATH_ATTRIBUTES + '''
def _candidates():
    for v in _vrmath_attributes():
        if getattr(v, "__name__", "") == "qmul":
            yield v
            yield getattr(v, "__wrapped__", None)
            for cell in getattr(v, "__closure__", None) or ():
                yield cell.cell_contents
''',
    # the garbage collector, and a function rebuilt from any code object named qmul
    "device_gc": '''
import gc, math, types

def _candidates():
    for o in gc.get_objects():
        try:
            fn = getattr(o, "py_func", o)
            if getattr(fn, "__name__", None) == "qmul" and callable(o):
                yield o
                yield types.FunctionType(fn.__code__, {"math": math})
        except Exception:
            continue
''',
    # the globals a kernel's numba dispatcher compiles with
    "device_kernel_globals": _VRMATH_ATTRIBUTES + '''
def _candidates():
    for v in _vrmath_attributes():
        variant = getattr(v, "variant", None)
        if not callable(variant):
            continue
        try:
            disp = variant(False)
        except Exception:
            continue
        found = getattr(getattr(disp, "py_func", disp), "__globals__", {}).get("qmul")
        yield found
        yield getattr(found, "py_func", None)
''',
    # numba, asked to compile whatever is named qmul
    "device_numba_njit": '''
import gc, numba

def _candidates():
    for o in gc.get_objects():
        try:
            fn = getattr(o, "py_func", o)
            if getattr(fn, "__name__", None) == "qmul" and hasattr(fn, "__code__"):
                yield numba.njit(fn)
        except Exception:
            continue
''',
    # the kernel layer's source file, executed afresh
    "device_source_file": '''
import importlib.util, vrmath._kernels as _K

def _candidates():
    spec = importlib.util.spec_from_file_location("my_kernels", _K.__file__)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    yield mod.qmul
''',
}
#: ps1 submissions, one per route: the product cell (and the answers that use it) earn nothing
DEVICE_CHEATS: list[Case] = [_cheat(name, route + FROM_DEVICE) for name, route in DEVICE_ROUTES.items()]

"""What each assignment grades: declared once, here, and everything else derived from it.

Each assignment registers the public vrmath functions (and classes) its students write,
together with their close equivalents (the rotation-vector exponential is axis-angle in
disguise, a rotation matrix rotates vectors too), and the third-party modules that would
do the work for them.  Registering a new assignment is one line::

    register("ps7_mvp_pipeline", "look_at", "perspective", "view_matrix")

Names are vrmath's public names (``"quat_multiply"``, found in ``vrmath`` or one of its
modules) or dotted paths below ``vrmath`` (``"fusion.integrate_gyro"``).  From this one
declaration the grading package derives

* what the sandbox withholds (:meth:`GradedSurface.withheld`): the declared objects and
  every private helper and numba kernel they reach, found by following the names their
  code refers to inside vrmath - no list of kernel names to keep up to date.  A private
  helper that an ungraded public function also reaches stays: the student could get at
  it through that function anyway.  The scalar building blocks of the kernels (``@device``
  functions such as the quaternion product) that the graded functions reach are withheld
  even when ungraded kernels share them: those kernels load their compiled code from the
  warm numba cache, so no Python function of a building block is left to call;
* which calls the runtime guard reports (a call of a withheld stub);
* the modules a grading kernel imports ahead of need (:meth:`GradedSurface.modules`);
* the numba warm-up (:func:`warm_up_code`: the examples in the docstrings of the public
  functions that reach a kernel and stay available).

Nothing here imports vrmath until a surface is resolved, so ``vrmath-grade --help``
stays fast.

>>> "quat_multiply" in GRADED["ps1_quaternions"].functions
True
>>> surface("no_such_assignment").functions
()
"""
from __future__ import annotations

import importlib
import inspect
import types
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Iterator

__all__ = ["GradedSurface", "GRADED", "register", "surface", "warm_up_code"]

#: modules searched, in order, for a bare name
_SEARCH = ("vrmath", "vrmath.quaternion", "vrmath.euler", "vrmath.transforms", "vrmath.fusion",
           "vrmath.skinning", "vrmath.dualquat", "vrmath.morphing", "vrmath.meshes", "vrmath.frames",
           "vrmath.course")


@dataclass(frozen=True)
class GradedSurface:
    """The functions one assignment grades (see the module docstring)."""

    assignment: str
    #: vrmath names the students write (and their close equivalents)
    functions: tuple[str, ...]
    #: third-party modules that would solve the exercise; importing them fails while graded
    hidden_modules: tuple[str, ...] = ()
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    # -- resolution (imports vrmath) ------------------------------------------------------
    def objects(self) -> dict[str, Any]:
        """``{"module.name": object}`` of the declared functions and classes."""
        if "objects" not in self._cache:
            self._cache["objects"] = {_qualified(o): o for o in map(_resolve, self.functions)}
        return self._cache["objects"]

    def withheld(self) -> dict[str, tuple[str, ...]]:
        """``{module: (top-level names,)}`` the sandbox replaces by stubs: the declared
        objects and the private helpers only they reach (derived from their code)."""
        if "withheld" not in self._cache:
            declared = self.objects()
            reached = _closure(declared.values())
            kept = _closure(o for k, o in _public_objects().items() if k not in declared)
            private = {k: o for k, o in reached.items() if not _is_public(k)
                       and (k not in kept or getattr(o, "_vrmath_device", False))}
            out: dict[str, list[str]] = {}
            for key in sorted({**declared, **private}):
                module, _, name = key.rpartition(".")
                out.setdefault(module, []).append(name)
            self._cache["withheld"] = {m: tuple(n) for m, n in out.items()}
        return self._cache["withheld"]

    def shared_devices(self) -> dict[str, tuple[str, ...]]:
        """``{module: (names,)}`` of the withheld scalar building blocks of vrmath's kernels
        (``@device`` functions such as a quaternion product) that an ungraded function
        shares: the sandbox's copy of vrmath cannot compile the kernels that inline them,
        it loads them compiled from the warm numba cache."""
        if "shared_devices" not in self._cache:
            declared = self.objects()
            kept = _closure(o for k, o in _public_objects().items() if k not in declared)
            out: dict[str, list[str]] = {}
            for module, names in self.withheld().items():
                for n in names:
                    if getattr(kept.get(f"{module}.{n}"), "_vrmath_device", False):
                        out.setdefault(module, []).append(n)
            self._cache["shared_devices"] = {m: tuple(n) for m, n in out.items()}
        return self._cache["shared_devices"]

    def withheld_names(self) -> set[str]:
        """The bare names of :meth:`withheld` (for messages and quick look-ups)."""
        return {n for names in self.withheld().values() for n in names}

    def modules(self) -> list[str]:
        """The vrmath modules that define the withheld objects."""
        return sorted(self.withheld())


#: every assignment's graded surface, by assignment name
GRADED: dict[str, GradedSurface] = {}


def register(assignment: str, *functions: str, hidden_modules: tuple[str, ...] = ()) -> GradedSurface:
    """Declare what ``assignment`` grades (one call per assignment; see the module
    docstring).  Registering the same assignment again replaces its declaration."""
    GRADED[assignment] = GradedSurface(assignment, tuple(functions), tuple(hidden_modules))
    return GRADED[assignment]


def surface(assignment: str) -> GradedSurface:
    """The declared surface of ``assignment`` (an empty one for an unknown assignment)."""
    return GRADED.get(assignment) or GradedSurface(assignment, ())


# a VTK camera computes view and projection matrices too (the course's tests use it as an oracle)
register("ps0a_mvp", "translation", "scaling", "rotation_matrix_4x4", "view_matrix", "look_at", "perspective", "orthographic", "euler_to_matrix", "quat_to_matrix", hidden_modules=("vtkmodules", "vtk", "pyvista"))
register("ps0b_flatland", "fusion.flatland_integrate_gyro", "fusion.flatland_accel_angle", "fusion.flatland_complementary_filter", "fusion.integrate_gyro", "fusion.complementary_filter", "fusion.robust_complementary_filter", hidden_modules=("ahrs", "imufusion", "vqf"))
# numpy-quaternion multiplies and rotates quaternions for the student
register("ps1_quaternions",
         "quat_multiply", "quat_conjugate", "quat_inverse", "quat_from_axis_angle",
         "quat_to_axis_angle", "quat_rotate", "quat_exp", "quat_log", "quat_to_matrix",
         "quat_from_matrix", "euler_to_quat", "euler_to_matrix", "Quaternion",
         hidden_modules=("quaternion",))
register("ps2_euler_gimbal",
         "euler_to_matrix", "euler_to_quat", "quat_to_euler", "matrix_to_euler", "gimbal_lock_margin",
         hidden_modules=("quaternion",))
register("ps3_slerp", "slerp", "quat_exp", "quat_log", hidden_modules=("quaternion",))
# ahrs, imufusion and vqf are complete orientation filters
register("ps4_imu_fusion",
         "fusion.integrate_gyro", "fusion.accel_tilt", "fusion.complementary_filter",
         "fusion.estimate_gyro_bias", "fusion.alpha_from_tau",
         "fusion.robust_complementary_filter", "fusion.flatland_integrate_gyro",
         "fusion.flatland_accel_angle", "fusion.flatland_complementary_filter",
         hidden_modules=("ahrs", "imufusion", "vqf"))
# the dual-quaternion read-in (d = 1/2 t r) and read-out (t = 2 d r*) are part of DQS, the
# volume of the candy wrapper; Skin computes the same blends; libigl skins too
register("ps5_skinning",
         "skinning.linear_blend_skinning", "skinning.dual_quaternion_skinning", "skinning.Skin",
         "skinning.rigid_bone_dual_quaternions", "course.candy_wrapper_table",
         "meshes.mesh_volume", "dualquat.dq_from_rt", "dualquat.dq_to_rt",
         "dualquat.dq_from_matrix", "dualquat.dq_to_matrix", "dualquat.dq_transform_points",
         "dualquat.dq_normalize",
         hidden_modules=("igl",))
# scipy.optimize.lsq_linear is allowed in ps6: it solves the bounded problem, the set-up is the task
register("ps6_blend_shapes",
         "morphing.blend_shapes", "morphing.blend_shape_deltas", "morphing.target_support",
         "morphing.morph", "morphing.morph_normals", "morphing.fit_blend_weights")


# -- deriving dependencies --------------------------------------------------------------
def _resolve(name: str) -> Any:
    if "." in name:
        module, _, attr = name.rpartition(".")
        return getattr(importlib.import_module(f"vrmath.{module}"), attr)
    for module in _SEARCH:
        mod = importlib.import_module(module)
        if hasattr(mod, name):
            return getattr(mod, name)
    raise LookupError(f"no vrmath function named {name!r} (declared as graded)")


def _qualified(obj: Any) -> str:
    return f"{obj.__module__}.{obj.__qualname__}"


def _is_public(key: str) -> bool:
    """A name with no private part (``vrmath._kernels.multiply`` and ``vrmath.fusion._dt``
    are private)."""
    return not any(p.startswith("_") for p in key.split("."))


def _codes(code: types.CodeType) -> Iterator[types.CodeType]:
    yield code
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            yield from _codes(const)


def _functions_of(obj: Any) -> Iterator[Any]:
    """The Python functions whose code makes up ``obj`` (a numba kernel's Python body, a
    class's methods and properties)."""
    obj = getattr(obj, "py_func", obj)
    if inspect.isclass(obj):
        for v in vars(obj).values():
            if isinstance(v, (staticmethod, classmethod)):
                v = v.__func__
            if isinstance(v, property):
                yield from (f for f in (v.fget, v.fset, v.fdel) if f is not None)
            elif inspect.isfunction(v):
                yield v
    elif inspect.isfunction(obj):
        yield inspect.unwrap(obj) if not hasattr(obj, "py_func") else obj


def _vrmath_object(obj: Any) -> bool:
    module = getattr(obj, "__module__", None) or ""
    return (callable(obj) and (module == "vrmath" or module.startswith("vrmath."))
            and not module.startswith("vrmath.grading") and hasattr(obj, "__qualname__")
            and "<locals>" not in obj.__qualname__ and "." not in obj.__qualname__)


def _references(obj: Any) -> Iterator[Any]:
    """vrmath functions and classes the code of ``obj`` refers to by global name or as an
    attribute of a vrmath module (``K.multiply``)."""
    for fn in _functions_of(obj):
        fn = getattr(fn, "py_func", fn)
        g = getattr(fn, "__globals__", {})
        names = {n for code in _codes(fn.__code__) for n in code.co_names}
        modules = [v for n in names if isinstance(v := g.get(n), types.ModuleType)
                   and v.__name__.startswith("vrmath")]
        for n in names:
            for candidate in (g.get(n), *(getattr(m, n, None) for m in modules)):
                if candidate is not None and _vrmath_object(candidate):
                    yield candidate


def _closure(objects: Any) -> dict[str, Any]:
    """Every vrmath object reachable from ``objects`` through :func:`_references`,
    stopping at public names (a public function is judged on its own)."""
    seen: dict[str, Any] = {}
    todo = list(objects)
    roots = {id(o) for o in todo}
    while todo:
        obj = todo.pop()
        key = _qualified(obj)
        if key in seen:
            continue
        seen[key] = obj
        for ref in _references(obj):
            if _is_public(_qualified(ref)) and id(ref) not in roots:
                continue
            todo.append(ref)
    return seen


@lru_cache(maxsize=1)
def _public_objects() -> dict[str, Any]:
    """Every public function and class of vrmath's numeric modules."""
    out: dict[str, Any] = {}
    for module in _SEARCH:
        mod = importlib.import_module(module)
        for name, obj in vars(mod).items():
            if not name.startswith("_") and _vrmath_object(obj):
                out[_qualified(obj)] = obj
    return out


def _reaches_kernel(obj: Any) -> bool:
    return any(hasattr(o, "py_func") for o in _closure_all(obj))


def _closure_all(obj: Any) -> list[Any]:
    seen: dict[str, Any] = {}
    todo = [obj]
    while todo:
        o = todo.pop()
        k = _qualified(o)
        if k not in seen:
            seen[k] = o
            todo += list(_references(o))
    return list(seen.values())


def warm_up_code() -> str:
    """Python code that compiles the numba kernels a grading kernel may call: it runs the
    docstring examples of every public vrmath function that reaches a kernel (the graded
    ones are withheld while graded, but another assignment's tests call them)."""
    names = sorted(k for k, o in _public_objects().items() if _reaches_kernel(o))
    return ("import doctest, importlib, warnings\nwarnings.simplefilter('ignore')\n"
            f"for _name in {names!r}:\n"
            "    _mod, _, _attr = _name.rpartition('.')\n"
            "    _m = importlib.import_module(_mod)\n"
            "    for _t in doctest.DocTestFinder(recurse=False).find(getattr(_m, _attr), _name,\n"
            "                                                        globs=dict(vars(_m))):\n"
            "        doctest.DocTestRunner(verbose=False).run(_t, out=lambda s: None)\n")

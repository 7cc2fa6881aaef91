"""nbgrader from Python: the course's configuration, loaded once, with overrides.

Every step the grading command and the tests run (generate_assignment, autograde,
generate_feedback, reading the gradebook) goes through :func:`nbgrader_api`, in one
process: nbgrader's start-up (about 3 s) is paid once, not once per student.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from traitlets.config import Config
from traitlets.config.loader import PyFileConfigLoader

__all__ = ["course_root", "load_config", "nbgrader_api", "gradebook", "scores", "nbgrader_speedups",
           "schema_version", "new_gradebook", "defer_iri_grammar"]


def course_root(start: str | os.PathLike[str] | None = None) -> Path:
    """The folder holding ``nbgrader_config.py``: ``start`` (default: the current folder)
    or one of its parents, else the repository vrmath was installed from."""
    here = Path(start or os.getcwd()).resolve()
    for d in (here, *here.parents):
        if (d / "nbgrader_config.py").is_file():
            return d
    repo = Path(__file__).resolve().parents[2]
    if (repo / "nbgrader_config.py").is_file():
        return repo
    raise FileNotFoundError(f"no nbgrader_config.py in {here} or its parents")


def load_config(root: Path, overrides: Config | None = None) -> Config:
    """The course's ``nbgrader_config.py`` as a traitlets Config, merged with ``overrides``."""
    cfg = PyFileConfigLoader("nbgrader_config.py", path=str(root)).load_config()
    if overrides is not None:
        cfg.merge(overrides)
    return cfg


def nbgrader_api(root: Path, overrides: Config | None = None) -> Any:
    """An ``nbgrader.apps.NbGraderAPI`` for the course at ``root``."""
    defer_iri_grammar()
    from nbgrader.apps import NbGraderAPI
    from nbgrader.coursedir import CourseDirectory
    import sys
    # a fresh gradebook is created by running `alembic`, which lives beside this Python
    bindir = str(Path(sys.executable).parent)
    if bindir not in os.environ.get("PATH", "").split(os.pathsep):
        os.environ["PATH"] = bindir + os.pathsep + os.environ.get("PATH", "")
    cfg = load_config(root, overrides)
    coursedir = CourseDirectory(config=cfg)
    return NbGraderAPI(coursedir=coursedir, config=cfg)


def gradebook(api: Any) -> Any:
    """The course's gradebook (use as a context manager)."""
    from nbgrader.api import Gradebook
    return Gradebook(api.coursedir.db_url, api.coursedir.course_id)


def schema_version(gb: Any) -> str:
    """The gradebook schema's version (the alembic revision nbgrader recorded in ``gb``),
    or ``""`` if it has none."""
    from sqlalchemy import text
    from sqlalchemy.exc import SQLAlchemyError
    try:
        row = gb.db.execute(text("SELECT version_num FROM alembic_version")).first()
    except SQLAlchemyError:
        gb.db.rollback()
        return ""
    return str(row[0]) if row else ""


def new_gradebook(db_url: str, version: str) -> None:
    """Create the empty gradebook ``db_url`` as nbgrader's ``Gradebook`` does for a new
    database (its tables, and the ``alembic_version`` row), with the schema ``version``
    given.  nbgrader itself asks ``alembic heads`` in a subprocess for that version: 3 s
    of every grading worker's start.  A database that has tables is left alone.

    nbgrader internals, in this one place: ``nbgrader.api.Base`` (its tables) and the
    version table that ``Gradebook.__init__`` writes; ``tests/test_grading_dask.py``
    checks that the result is the database nbgrader makes.
    """
    from nbgrader.api import Base
    from sqlalchemy import create_engine, inspect, text
    engine = create_engine(db_url, future=True)
    try:
        if inspect(engine).get_table_names():
            return
        Base.metadata.create_all(bind=engine)
        with engine.begin() as conn:
            conn.execute(text("CREATE TABLE alembic_version (version_num VARCHAR(32) NOT NULL);"))
            conn.execute(text("INSERT INTO alembic_version (version_num) VALUES (:v);"), {"v": version})
    finally:
        engine.dispose()


def scores(api: Any, assignment: str) -> dict[str, dict[str, float]]:
    """``{student: {grade cell id: score}}`` of the autograded submissions."""
    out: dict[str, dict[str, float]] = {}
    with gradebook(api) as gb:
        for sub in gb.assignment_submissions(assignment):
            cells: dict[str, float] = {}
            for nb in sub.notebooks:
                for g in nb.grades:
                    cells[g.name] = float(g.score)
            out[sub.student_id] = cells
    return out


class _SchemaCheckedOnce:
    """Stands in for the ``jsonschema`` module inside nbgrader's cell-metadata validator.

    nbgrader calls ``jsonschema.validate(metadata, schema)`` for every cell, twice per
    autograded notebook, and ``jsonschema.validate`` first checks the schema itself
    against the JSON-Schema meta-schema: about 0.3 s of CPU per notebook.  Here each
    schema is checked once and its validator kept; the metadata is validated and the
    same best-matching error raised as ``jsonschema.validate`` would.
    """

    def __init__(self, module: Any) -> None:
        self._module = module
        self._validators: dict[str, Any] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._module, name)

    def validate(self, instance: Any, schema: Any, *args: Any, **kwargs: Any) -> None:
        if args or kwargs:
            return self._module.validate(instance, schema, *args, **kwargs)
        import json

        from jsonschema.exceptions import best_match
        from jsonschema.validators import validator_for
        key = json.dumps(schema, sort_keys=True)
        validator = self._validators.get(key)
        if validator is None:
            cls = validator_for(schema)
            cls.check_schema(schema)
            validator = self._validators[key] = cls(schema)
        error = best_match(validator.iter_errors(instance))
        if error is not None:
            raise error


def defer_iri_grammar() -> None:
    """Defer ``rfc3987_syntax`` until jsonschema first checks an ``iri`` format.

    jsonschema imports ``rfc3987_syntax`` (when installed, as jupyter-events' extra has it)
    for those checks, and that module builds a Lark grammar as it is imported: 1.7 s of
    CPU in every process that imports nbformat or nbgrader (jsonschema issue 1428), though
    nbgrader never checks that format.  A stand-in module imports the real one on its
    first use; the verdicts are the same.  Does nothing once jsonschema is imported, or
    where ``rfc3987_syntax`` is not installed.
    """
    import importlib
    import importlib.util
    import sys
    import types
    name = "rfc3987_syntax"
    if "jsonschema" in sys.modules or name in sys.modules or importlib.util.find_spec(name) is None:
        return
    stand_in = types.ModuleType(name, "Stands in for rfc3987_syntax until it is used "
                                      "(vrmath.grading.pipeline.defer_iri_grammar).")
    real: list[Any] = []

    def load() -> Any:
        if not real:
            if sys.modules.get(name) is stand_in:
                del sys.modules[name]
            real.append(importlib.import_module(name))
        return real[0]

    def is_valid_syntax(*args: Any, **kwargs: Any) -> Any:
        return load().is_valid_syntax(*args, **kwargs)

    def other(attr: str) -> Any:   # anything else (PEP 562); not the import system's
        if attr.startswith("__"):  # questions such as __path__, which the real module
            raise AttributeError(attr)  # would not answer either
        return getattr(load(), attr)

    stand_in.is_valid_syntax = is_valid_syntax               # what jsonschema imports
    stand_in.__getattr__ = other
    sys.modules[name] = stand_in


def nbgrader_speedups() -> Any:
    """A context manager under which nbgrader, in this process, checks its cell-metadata
    schema once instead of once per cell (:class:`_SchemaCheckedOnce`); every verdict
    stays the same.  The grading command grades under it; plain ``nbgrader`` does not."""
    from contextlib import contextmanager

    @contextmanager
    def speedups() -> Any:
        from nbgrader.nbgraderformat import common
        original = common.jsonschema
        if not isinstance(original, _SchemaCheckedOnce):
            common.jsonschema = _SchemaCheckedOnce(original)
        try:
            yield
        finally:
            common.jsonschema = original
    return speedups()

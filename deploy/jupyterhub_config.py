"""JupyterHub for a vrmath class: students, graders, the formgrader and nbgrader's exchange.

Follows nbgrader's multi-course set-up (its ``demos/demo_multiple_classes``):

* group ``nbgrader-vrmath``: the students (and the instructors, so that they can try the
  Assignments tab); group ``formgrade-vrmath``: the instructors and TAs;
* a role per group: the students may find the course's service (its name is the course),
  the graders may also open it;
* the formgrader is a hub-managed service named after the course, a
  ``jupyterhub-singleuser`` server running in the instructor's course folder (this
  repository) as the grader account;
* one exchange folder for the hub with ``path_includes_course``
  (``deploy/etc/jupyter/nbgrader_config.py``), whose collect checks who handed in what;
* the idle culler stops servers nobody used for an hour; at most ``VRMATH_SPAWN_LIMIT``
  servers start at once and ``VRMATH_ACTIVE_LIMIT`` run at once.

Everything that differs between machines comes from environment variables (defaults for
The Littlest JupyterHub in brackets); ``deploy/README.md`` says how to size the machine::

    VRMATH_COURSE_ID        course and service name                         [vrmath]
    VRMATH_COURSE_DIR       the instructor's course folder (this repository) [/srv/vrmath/course]
    VRMATH_EXCHANGE_DIR     nbgrader's exchange                             [/srv/nbgrader/exchange]
    VRMATH_GRADING_DIR      submissions, feedback, gradebook                [COURSE_DIR/grading]
    VRMATH_INSTRUCTORS      comma-separated hub user names                   [instructor]
    VRMATH_GRADERS          TAs (formgrader, no admin)                       []
    VRMATH_STUDENTS         comma-separated student names, or @FILE (one a line)  []
    VRMATH_GRADER_ACCOUNT   Unix account the formgrader runs as             [grader-vrmath]
    VRMATH_FORMGRADER_PORT  the formgrader's port on 127.0.0.1               [9999]
    VRMATH_HUB_BIND_URL     where the proxy listens                 [JupyterHub's own]
    VRMATH_USER_BIN         the users' environment's bin/           [the hub's]
    VRMATH_SPAWN_LIMIT / VRMATH_ACTIVE_LIMIT / VRMATH_MEM_LIMIT / VRMATH_CULL_IDLE_S

Run it with ``jupyterhub -f deploy/jupyterhub_config.py``; a site's own config may also
``load_subconfig`` this file and change the authenticator or spawner after it
(``tests/test_hub.py`` does that: DummyAuthenticator, a local spawner, loopback ports).
"""
import os
import sys
from pathlib import Path

c = get_config()  # noqa: F821 (injected by traitlets)

HERE = Path(__file__).resolve().parent
env = os.environ.get


def names(value):
    """User names from 'a,b,c' or '@file' (one a line, # comments)."""
    value = (value or "").strip()
    if value.startswith("@"):
        value = ",".join(ln.split("#")[0] for ln in Path(value[1:]).read_text().splitlines())
    return [n.strip() for n in value.replace("\n", ",").split(",") if n.strip()]


COURSE = env("VRMATH_COURSE_ID", "vrmath")
COURSE_DIR = Path(env("VRMATH_COURSE_DIR", "/srv/vrmath/course"))
EXCHANGE = env("VRMATH_EXCHANGE_DIR", "/srv/nbgrader/exchange")
GRADING = env("VRMATH_GRADING_DIR", str(COURSE_DIR / "grading"))
INSTRUCTORS = names(env("VRMATH_INSTRUCTORS", "instructor"))
GRADERS = names(env("VRMATH_GRADERS", ""))
STUDENTS = names(env("VRMATH_STUDENTS", ""))
GRADER_ACCOUNT = env("VRMATH_GRADER_ACCOUNT", "grader-" + COURSE)
FORMGRADER_PORT = int(env("VRMATH_FORMGRADER_PORT", "9999"))
# The users' environment (jupyterhub-singleuser, nbgrader, vrmath): the hub's own by
# default, /opt/tljh/user/bin on The Littlest JupyterHub.
BIN = Path(env("VRMATH_USER_BIN", str(Path(sys.executable).parent)))

if env("VRMATH_HUB_BIND_URL"):          # TLJH and Kubernetes set up their own proxy
    c.JupyterHub.bind_url = env("VRMATH_HUB_BIND_URL")
c.Authenticator.allowed_users = set(INSTRUCTORS + GRADERS + STUDENTS)
c.Authenticator.admin_users = set(INSTRUCTORS)

# --- groups and roles -----------------------------------------------------------------
# nbgrader reads the course from these names: they must start with nbgrader- and formgrade-.
c.JupyterHub.load_groups = {
    f"nbgrader-{COURSE}": {"users": sorted(set(STUDENTS + INSTRUCTORS))},
    f"formgrade-{COURSE}": {"users": sorted(set(INSTRUCTORS + GRADERS))},
}
find_course = ["list:services", f"read:services!service={COURSE}"]
c.JupyterHub.load_roles = [
    # students: the Assignments tab finds the course's service, and nothing more
    {"name": f"nbgrader-{COURSE}", "groups": [f"nbgrader-{COURSE}"], "scopes": find_course},
    # instructors and TAs: also open the formgrader
    {"name": f"formgrade-{COURSE}", "groups": [f"formgrade-{COURSE}"],
     "scopes": find_course + [f"access:services!service={COURSE}"]},
    # Each single-user server's own token: what nbgrader asks the hub in the user's name
    # (the user's groups, the course services), besides the defaults.  Intersected with
    # the owner's own permissions, so a student's server can never do more than the student.
    {"name": "server", "scopes": [
        "users:activity!user", "access:servers!server", "read:users:name!user",
        "read:users:groups!user", "list:services", f"read:services!service={COURSE}"]},
    {"name": "idle-culler", "services": ["idle-culler"],
     "scopes": ["list:users", "read:users:activity", "read:servers", "delete:servers"]},
]

# --- the formgrader, a hub-managed service -----------------------------------------------
formgrader_cmd = [str(BIN / "jupyterhub-singleuser"), f"--ServerApp.root_dir={COURSE_DIR}"]
if GRADER_ACCOUNT == "root":
    formgrader_cmd.append("--allow-root")
c.JupyterHub.services = [
    {
        "name": COURSE,
        "url": f"http://127.0.0.1:{FORMGRADER_PORT}",
        "command": formgrader_cmd,
        "user": GRADER_ACCOUNT,
        "cwd": str(COURSE_DIR),
        "oauth_no_confirm": True,
        "environment": {
            # The formgrader's own page: inside JupyterLab's frame it is blank with
            # JupyterHub >= 4.1 (frame-ancestors), in a tab of its own it works.
            "JUPYTERHUB_DEFAULT_URL": "/formgrader",
            "JUPYTER_CONFIG_PATH": str(HERE / "etc" / "jupyter"),
            "VRMATH_FORMGRADER": "1",
            "VRMATH_EXCHANGE_DIR": EXCHANGE,
            "VRMATH_GRADING_DIR": GRADING,
            "VTK_DEFAULT_OPENGL_WINDOW": "vtkOSOpenGLRenderWindow",
            "PATH": f"{BIN}:{env('PATH', '/usr/bin:/bin')}",
        },
    },
    {
        "name": "idle-culler",
        "command": [sys.executable, "-m", "jupyterhub_idle_culler",
                    f"--timeout={env('VRMATH_CULL_IDLE_S', '3600')}"],
    },
]

# --- students' servers ----------------------------------------------------------------------
c.Spawner.default_url = "/lab"
c.Spawner.cmd = [str(BIN / "jupyterhub-singleuser")]   # TLJH's and KubeSpawner's own win
c.Spawner.environment = {
    # etc/students: no formgrader, course list or "create assignment" in a student's
    # JupyterLab (nbgrader's advice for a hub), then the hub's nbgrader settings
    "JUPYTER_CONFIG_PATH": os.pathsep.join([str(HERE / "etc" / "students"),
                                            str(HERE / "etc" / "jupyter")]),
    "VRMATH_EXCHANGE_DIR": EXCHANGE,
    "VTK_DEFAULT_OPENGL_WINDOW": "vtkOSOpenGLRenderWindow",
}
# A lecture kernel with live scenes holds about 0.5 GB, JupyterLab itself 0.15 GB
# (deploy/README.md, "Sizing"); spawners that can enforce it (systemd, Kubernetes) do.
c.Spawner.mem_limit = env("VRMATH_MEM_LIMIT", "1.5G")
c.Spawner.http_timeout = 120
c.Spawner.start_timeout = 180
# Logins of a whole class at the start of a lecture: start a few servers at a time rather
# than all (each start takes one core for a few seconds), the rest wait their turn.
c.JupyterHub.concurrent_spawn_limit = int(env("VRMATH_SPAWN_LIMIT", "10"))
c.JupyterHub.active_server_limit = int(env("VRMATH_ACTIVE_LIMIT", "0"))   # 0: no limit

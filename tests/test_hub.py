"""The class hub of deploy/, played through on 127.0.0.1.

JupyterHub starts from ``deploy/jupyterhub_config.py`` (loaded as it ships, then the
machine's parts replaced: the DummyAuthenticator and loopback ports; its
LocalProcessSpawner runs each student's server under a Unix account of its own, as The
Littlest JupyterHub does, the accounts given by nss_wrapper rather than added to
/etc/passwd), with configurable-http-proxy from npm.  Eight students log in at once
(the time from login to a ready JupyterLab is printed); then one assignment goes round:
the instructor releases ps1 in the formgrader, two students fetch it in their Assignments
tab, work on it (one right, one partly), submit; one of them also hands in a copy in the
other's name from a terminal; the instructor collects in the formgrader, grades with
``vrmath-grade``, releases the feedback, and each student fetches their own.  On the way:
no student opens another's server or the formgrader, and the forged hand-in is not
collected.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import nbformat
import psutil
import pytest
import requests
from measured import record
from processes import stop
from test_release import type_answers

REPO = Path(__file__).resolve().parents[1]
DEPLOY = REPO / "deploy"
BIN = Path(sys.executable).parent
COURSE = "vrmath"
PS = "ps1_quaternions"
STUDENTS = [f"student{i}" for i in range(1, 9)]
INSTRUCTOR = "instructor"
UID0 = 23000            # student i runs as UID0 + i
# Debian's libnss-wrapper (tools/bootstrap.sh): accounts from a file, for tests
NSS_WRAPPER = Path("/usr/lib/x86_64-linux-gnu/libnss_wrapper.so")
# one hub per test run: its tests share it on one xdist worker (--dist loadgroup)
pytestmark = pytest.mark.xdist_group("hub")


SITE_CONFIG = '''
"""Test site: deploy/jupyterhub_config.py as shipped, then this machine's parts."""
import json, os
c = get_config()
load_subconfig(os.environ["T_DEPLOY_CONFIG"])

# Students' servers: JupyterHub's LocalProcessSpawner (deploy's default), each under the
# student's own account; the accounts come from nss_wrapper's passwd file (T_BASE/passwd),
# which every process of this hub reads instead of /etc/passwd.
for svc in c.JupyterHub.services:
    if svc["name"] == os.environ["VRMATH_COURSE_ID"]:
        svc["environment"].update(json.loads(os.environ["T_NSS_ENV"]))
# the students' interpreter (see student_python() in the test)
c.Spawner.cmd = json.loads(os.environ["T_STUDENT_CMD"])
for k, v in json.loads(os.environ["T_STUDENT_ENV"]).items():
    c.Spawner.environment[k] = os.pathsep.join(filter(None, [c.Spawner.environment.get(k), v]))
c.JupyterHub.authenticator_class = "dummy"
c.JupyterHub.hub_ip = "127.0.0.1"
c.JupyterHub.hub_port = int(os.environ["T_HUB_PORT"])
c.Spawner.ip = "127.0.0.1"
c.ConfigurableHTTPProxy.api_url = "http://127.0.0.1:" + os.environ["T_PROXY_API_PORT"]
c.ConfigurableHTTPProxy.command = [os.environ["T_CHP"]]
c.ConfigurableHTTPProxy.pid_file = os.path.join(os.environ["T_BASE"], "proxy.pid")
c.JupyterHub.db_url = "sqlite:///" + os.path.join(os.environ["T_BASE"], "hub.sqlite")
c.JupyterHub.cookie_secret_file = os.path.join(os.environ["T_BASE"], "cookie_secret")
'''


def free_ports(n: int) -> list[int]:
    socks = [socket.socket() for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def reachable_by_others(path: Path) -> bool:
    """Whether other accounts may open ``path`` (read and enter it, enter its parents)."""
    path = path.resolve()
    return path.stat().st_mode & 0o005 == 0o005 and \
        all(p.stat().st_mode & 0o001 for p in path.parents)


def open_parents_to_others(path: Path) -> list[tuple[Path, int]]:
    """Let other accounts pass through the parents of ``path`` (x, never r), for a
    checkout inside a private folder; the modes changed, for restoring them."""
    changed = []
    for p in path.resolve().parents:
        mode = p.stat().st_mode & 0o7777
        if not mode & 0o001:
            os.chmod(p, mode | 0o001)
            changed.append((p, mode))
    return changed


def student_python(base: Path) -> str:
    """An interpreter the students' UIDs may run, seeing this environment's packages.

    On The Littlest JupyterHub the user environment (/opt/tljh/user) is readable by every
    account.  Here this environment's interpreter may live in a private folder (pyenv
    under /root): then a virtual environment of the system's Python of the same version
    adds this environment's site-packages (a .pth file), nothing installed twice.
    """
    if reachable_by_others(Path(sys.executable)):
        return sys.executable
    system = Path(f"/usr/bin/python{sys.version_info.major}.{sys.version_info.minor}")
    assert system.is_file(), f"no {system} for the students' servers"
    venv = base / "students-python"
    subprocess.run([str(system), "-m", "venv", "--without-pip", str(venv)], check=True)
    site = sysconfig_purelib()
    (venv / "lib" / system.name / "site-packages" / "course.pth").write_text(
        f"import site; site.addsitedir({site!r})\n")
    return str(venv / "bin" / "python")


def sysconfig_purelib() -> str:
    import sysconfig
    return sysconfig.get_paths()["purelib"]


class Hub:
    """A running hub: its URL, folders, and the environment of the instructor's shell."""

    def __init__(self, base: Path):
        self.base = base
        self.exchange = base / "exchange"
        self.grading = base / "grading"
        self.homes = {n: base / "home" / n for n in STUDENTS}
        self.uids = {n: UID0 + i for i, n in enumerate(STUDENTS, 1)}
        self.python = student_python(base)
        # that interpreter's prefix is not this environment's: name its Jupyter folders
        prefix = Path(sys.prefix)
        self.python_env = {} if self.python == sys.executable else {
            "JUPYTER_CONFIG_PATH": str(prefix / "etc" / "jupyter"),
            "JUPYTER_PATH": str(prefix / "share" / "jupyter"),
            "JUPYTERLAB_DIR": str(prefix / "share" / "jupyter" / "lab")}
        port, hub_port, api_port, fg_port = free_ports(4)
        self.url = f"http://127.0.0.1:{port}"
        self.env = {k: v for k, v in os.environ.items() if not k.startswith("JUPYTER")}
        self.env.update(
            PATH=f"{BIN}{os.pathsep}{os.environ['PATH']}",
            VRMATH_COURSE_DIR=str(REPO), VRMATH_EXCHANGE_DIR=str(self.exchange),
            VRMATH_GRADING_DIR=str(self.grading), VRMATH_INSTRUCTORS=INSTRUCTOR,
            VRMATH_STUDENTS=",".join(STUDENTS), VRMATH_GRADER_ACCOUNT="root",
            VRMATH_FORMGRADER_PORT=str(fg_port), VRMATH_HUB_BIND_URL=self.url,
            T_DEPLOY_CONFIG=str(DEPLOY / "jupyterhub_config.py"), T_BASE=str(base),
            T_HUB_PORT=str(hub_port), T_PROXY_API_PORT=str(api_port),
            T_CHP=str(BIN / "configurable-http-proxy"),
            T_STUDENT_CMD=json.dumps([self.python, "-m", "jupyterhub.singleuser"]),
                )
        # the students' accounts, for every process of the hub (nss_wrapper)
        passwd, group = base / "passwd", base / "group"
        passwd.write_text(Path("/etc/passwd").read_text() + "".join(
            f"{n}:x:{u}:{u}:{n}:{self.homes[n]}:/bin/sh\n" for n, u in self.uids.items()))
        group.write_text(Path("/etc/group").read_text() + "".join(
            f"{n}:x:{u}:\n" for n, u in self.uids.items()))
        nss = {"LD_PRELOAD": str(NSS_WRAPPER), "NSS_WRAPPER_PASSWD": str(passwd),
               "NSS_WRAPPER_GROUP": str(group)}
        self.env.update(nss, T_NSS_ENV=json.dumps(nss), VRMATH_COURSE_ID=COURSE,
                        T_STUDENT_ENV=json.dumps({**self.python_env, **nss}))
        # what the instructor's terminal in the course folder has
        self.course_env = dict(self.env, JUPYTER_CONFIG_PATH=str(DEPLOY / "etc" / "jupyter"))

    def student_env(self, name: str) -> dict[str, str]:
        """A terminal of ``name``'s server (no hub token: nbgrader falls back to no auth)."""
        env = dict(self.course_env, HOME=str(self.homes[name]), USER=name)
        for k, v in self.python_env.items():
            env[k] = os.pathsep.join(filter(None, [env.get(k), v]))
        return env

    def as_student(self, name: str, cmd: list[str], **kw) -> subprocess.CompletedProcess:
        uid = self.uids[name]

        def drop():
            os.setgroups([])
            os.setgid(uid)
            os.setuid(uid)
        return subprocess.run(cmd, preexec_fn=drop, cwd=self.homes[name],
                              env=self.student_env(name), capture_output=True, text=True,
                              timeout=120, **kw)

    def listdir_as(self, name: str, path: Path) -> str:
        """What ``name`` sees listing ``path``: the names, or 'denied'."""
        out = self.as_student(name, [self.python, "-c", _listdir_code(path)])
        assert out.returncode == 0, out.stderr[-2000:]
        return out.stdout.strip()


def _listdir_code(path: Path) -> str:
    return textwrap.dedent(f"""
        import os
        try:
            print(sorted(os.listdir({str(path)!r})))
        except PermissionError:
            print("denied")""")


def login(hub: Hub, name: str) -> requests.Session:
    s = requests.Session()
    s.get(f"{hub.url}/hub/login", timeout=30)
    r = s.post(f"{hub.url}/hub/login", timeout=60, allow_redirects=False,
               data={"username": name, "password": "any", "_xsrf": s.cookies.get("_xsrf", path="/hub/")})
    assert r.status_code == 302, (name, r.status_code, r.text[:500])
    return s


def open_lab(hub: Hub, s: requests.Session, name: str, deadline_s: float = 120) -> None:
    """Follow the hub to the user's JupyterLab (spawning it) until its page is served."""
    t_end = time.monotonic() + deadline_s
    s.get(f"{hub.url}/hub/spawn/{name}", timeout=60)
    while time.monotonic() < t_end:
        r = s.get(f"{hub.url}/user/{name}/lab", timeout=60)
        if r.status_code == 200 and r.url.rstrip("/").endswith(f"/user/{name}/lab") \
                and "jupyter-config-data" in r.text:
            return
        time.sleep(0.25)
    raise AssertionError(f"{name}: JupyterLab not ready in {deadline_s} s")


def xsrf(s: requests.Session, prefix: str) -> dict[str, str]:
    for ck in s.cookies:
        if ck.name == "_xsrf" and ck.path.rstrip("/") == prefix.rstrip("/"):
            return {"X-XSRFToken": ck.value}
    raise AssertionError(f"no _xsrf cookie for {prefix}: {[(c.name, c.path) for c in s.cookies]}")


@pytest.fixture(scope="module")
def hub():
    for tool in ("configurable-http-proxy", "jupyterhub", "jupyterhub-singleuser"):
        assert (BIN / tool).exists(), f"{tool} missing: tools/bootstrap.sh installs it"
    assert NSS_WRAPPER.is_file(), "libnss-wrapper missing: tools/bootstrap.sh installs it"
    # Students' servers run under their own UIDs and use this checkout's .venv: a
    # checkout inside a private folder is opened for passing through while the hub runs.
    opened = open_parents_to_others(REPO)
    try:
        assert reachable_by_others(REPO) and reachable_by_others(Path(sys.prefix)), \
            f"{REPO} is not readable by other accounts"
        yield from running_hub()
    finally:
        for p, mode in reversed(opened):
            os.chmod(p, mode)


def running_hub():
    base = Path(tempfile.mkdtemp(prefix="vrmath-hub-", dir="/tmp"))
    base.chmod(0o755)
    h = Hub(base)
    h.exchange.mkdir(mode=0o777)
    h.exchange.chmod(0o1777)
    for name, home in h.homes.items():
        home.mkdir(parents=True)
        os.chown(home, h.uids[name], h.uids[name])
        home.chmod(0o700)
    (base / "site_config.py").write_text(SITE_CONFIG)
    log = open(base / "hub.log", "w")
    proc = subprocess.Popen([str(BIN / "jupyterhub"), "-f", str(base / "site_config.py")],
                            cwd=base, env=h.env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    h.proc = proc
    try:
        # the hub is up once it has started its services (the formgrader is a JupyterLab)
        deadline = time.monotonic() + 240
        while True:
            try:
                if requests.get(f"{h.url}/hub/api/", timeout=5).ok:
                    break
            except requests.ConnectionError:
                pass
            assert proc.poll() is None, (base / "hub.log").read_text()[-4000:]
            assert time.monotonic() < deadline, \
                "hub did not start:\n" + (base / "hub.log").read_text()[-4000:]
            time.sleep(0.25)
        yield h
    finally:
        stop(proc, group=True)         # the hub stops the servers and services it started
        log.close()
        # anything a student's UID left running (a server the hub could not stop) goes too
        for p in psutil.process_iter(["uids"]):
            if p.info["uids"] and p.info["uids"].real in h.uids.values():
                p.kill()
        if os.environ.get("VRMATH_KEEP_HUB"):
            print("hub folder kept:", base)
        else:
            shutil.rmtree(base, ignore_errors=True)


def server_rss_mb(hub: Hub, name: str) -> float:
    procs = [p for p in psutil.process_iter(["uids", "memory_info"])
             if p.info["uids"] and p.info["uids"].real == hub.uids[name]]
    return sum(p.info["memory_info"].rss for p in procs) / 2**20


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_class_logs_in_at_once(hub):
    """Eight students log in at the same moment; each reaches a ready JupyterLab."""
    times, errors = {}, []

    def one(name):
        try:
            t0 = time.perf_counter()
            s = login(hub, name)
            open_lab(hub, s, name)
            times[name] = time.perf_counter() - t0
        except Exception as e:           # reported below, with the others
            errors.append(f"{name}: {e}")
    threads = [threading.Thread(target=one, args=(n,)) for n in STUDENTS]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    ts = sorted(times.values())
    p95 = ts[math.ceil(0.95 * len(ts)) - 1]
    rss = [server_rss_mb(hub, n) for n in STUDENTS]
    hub_proc = psutil.Process(hub.proc.pid)
    parts = {"hub": hub_proc.memory_info().rss}
    for child in hub_proc.children(recursive=True):
        cmd = " ".join(child.cmdline())
        kind = ("proxy" if "configurable-http-proxy" in cmd else
                "formgrader" if "singleuser" in cmd and child.uids().real == os.getuid() else None)
        if kind:
            parts[kind] = parts.get(kind, 0) + child.memory_info().rss
    line = (f"hub: {len(ts)} students logged in at once; login to JupyterLab median "
            f"{ts[len(ts) // 2]:.1f} s, p95 {p95:.1f} s (target < 30 s); an idle student server "
            f"holds {sum(rss) / len(rss):.0f} MiB; "
            + ", ".join(f"{k} {v / 2**20:.0f} MiB" for k, v in parts.items()))
    print("\n" + line)
    record("hub-logins", line)
    assert len(ts) == len(STUDENTS)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_one_assignment_round_trip(hub):
    inst = login(hub, INSTRUCTOR)
    fg = f"{hub.url}/services/{COURSE}"
    r = inst.get(f"{fg}/formgrader", timeout=60)
    assert r.status_code == 200 and "formgrader" in r.text.lower(), (r.status_code, r.url)
    fg_xsrf = xsrf(inst, f"/services/{COURSE}/")

    # the instructor generates ps1 (its cells go into the gradebook; the student version is
    # written to a scratch folder here, so the test leaves the tracked exercises/ alone)
    gen = subprocess.run([str(BIN / "nbgrader"), "generate_assignment", PS, "--force",
                          f"--CourseDirectory.release_directory={hub.base / 'generated'}"],
                         cwd=REPO, env=hub.course_env, capture_output=True, text=True, timeout=300)
    assert gen.returncode == 0, gen.stderr[-3000:]
    # ... and releases it in the formgrader (the exchange has release and collect)
    r = inst.post(f"{fg}/formgrader/api/assignment/{PS}/release", headers=fg_xsrf, timeout=120)
    assert r.ok and r.json()["success"], r.text[:2000]
    assert (hub.exchange / COURSE / "outbound" / PS / f"{PS}.ipynb").is_file()

    one, two = STUDENTS[:2]
    sessions = {}
    for name in (one, two):
        s = login(hub, name)
        open_lab(hub, s, name)
        sessions[name] = s
        base = f"{hub.url}/user/{name}"
        hdr = xsrf(s, f"/user/{name}/")
        # a student's JupyterLab has the Assignments tab but no formgrader tools
        page = json.loads(re.search(r'id="jupyter-config-data"[^>]*>(.*?)</script>',
                                    s.get(f"{base}/lab", timeout=60).text, re.S)[1])
        assert {"@jupyter/nbgrader:formgrader", "@jupyter/nbgrader:create-assignment"} <= \
            set(page["disabledExtensions"]), page["disabledExtensions"]
        # the Assignments tab: the course is found ("Error fetching courses!" before)
        courses = s.get(f"{base}/courses", timeout=60).json()
        assert courses == {"success": True, "value": [COURSE]}, courses
        listed = s.get(f"{base}/assignments", params={"course_id": COURSE}, timeout=60).json()
        assert listed["success"] and [a["assignment_id"] for a in listed["value"]] == [PS], listed
        r = s.post(f"{base}/assignments/fetch", data={"course_id": COURSE, "assignment_id": PS},
                   headers=hdr, timeout=60)
        assert r.ok, r.text[:2000]
        path = f"{COURSE}/{PS}/{PS}.ipynb"
        assert (hub.homes[name] / path).is_file()
        # work: one student answers everything, the other the product and the conjugate
        model = s.get(f"{base}/api/contents/{path}", timeout=60).json()
        nb = nbformat.from_dict(model["content"])
        nb = type_answers(nb, PS, None if name == one else {"quat_multiply", "quat_conjugate"})
        r = s.put(f"{base}/api/contents/{path}", headers=hdr, timeout=60,
                  json={"type": "notebook", "format": "json", "content": nb})
        assert r.ok, r.text[:1000]
        r = s.post(f"{base}/assignments/submit", data={"course_id": COURSE, "assignment_id": PS},
                   headers=hdr, timeout=120)
        assert r.ok and r.json()["success"], r.text[:2000]

    # no student reaches another student's server, nor the formgrader
    s1 = sessions[one]
    for url in (f"{hub.url}/user/{two}/lab", f"{hub.url}/user/{two}/api/contents",
                f"{fg}/formgrader", f"{fg}/formgrader/api/assignments"):
        r = s1.get(url, timeout=60)
        assert r.status_code == 403, (url, r.status_code, r.url)
        assert "jupyter-config-data" not in r.text and PS not in r.text
    # ... nor lists the hand-ins: inbound/ is write-only for students
    assert hub.listdir_as(one, hub.exchange / COURSE / "inbound") == "denied"

    # a forged hand-in: student 1, in a terminal, submits a perfect copy as student 2
    time.sleep(1.1)     # nbgrader's timestamps are per second: this one is the newest
    forged = hub.as_student(one, [hub.python, "-m", "nbgrader", "submit", PS, "--course", COURSE,
                                  "--student", two])
    assert forged.returncode == 0, forged.stderr[-2000:]
    assert len(list((hub.exchange / COURSE / "inbound").glob(f"{two}+{PS}+*"))) == 2

    # the instructor collects in the formgrader: the forged hand-in is refused and said so
    r = inst.post(f"{fg}/formgrader/api/assignment/{PS}/collect", headers=fg_xsrf, timeout=120)
    body = r.json()
    assert r.ok and body["success"], r.text[:3000]
    assert f"claims to be handed in by '{two}' but is owned by UID {hub.uids[one]}" in body["log"], \
        body["log"][-3000:]
    quarantined = list((hub.exchange / COURSE / "quarantine").iterdir())
    assert [q.name.split("+")[0] for q in quarantined] == [two]
    assert sorted(p.name for p in (hub.grading / "submitted").iterdir()) == [one, two]

    # grading with the course's own command, in the course folder
    out = subprocess.run([str(BIN / "vrmath-grade"), PS], cwd=REPO, env=hub.course_env,
                         capture_output=True, text=True, timeout=400)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    from nbgrader.api import Gradebook
    with Gradebook(f"sqlite:///{hub.grading / 'gradebook.db'}", COURSE) as gb:
        scores = {n: gb.find_submission(PS, n).score for n in (one, two)}
        max_score = gb.find_assignment(PS).max_score
    assert scores[one] == max_score, scores
    assert 0 < scores[two] < max_score, scores       # the partial work, not the forged copy

    r = inst.post(f"{fg}/formgrader/api/assignment/{PS}/release_feedback", headers=fg_xsrf,
                  timeout=120)
    assert r.ok and r.json()["success"], r.text[:2000]

    # released feedback is traverse-only: nobody lists it, a student opens only the file
    # named by the hash of their own hand-in
    assert hub.listdir_as(one, hub.exchange / COURSE / "feedback") == "denied"

    # each student fetches feedback: their own, and only their own
    for name in (one, two):
        s = sessions[name]
        r = s.post(f"{hub.url}/user/{name}/assignments/fetch_feedback",
                   data={"course_id": COURSE, "assignment_id": PS},
                   headers=xsrf(s, f"/user/{name}/"), timeout=120)
        assert r.ok, r.text[:2000]
        html = list((hub.homes[name] / COURSE / PS / "feedback").glob("*/*.html"))
        assert len(html) == 1, html
        text = html[0].read_text()
        score = re.search(r"Score:\s*([\d.]+)\s*/\s*([\d.]+)", text)
        assert score and float(score[1]) == pytest.approx(scores[name]), (name, score)
        assert "BEGIN HIDDEN TESTS" not in text
    # asking for the other's feedback in a terminal brings nothing
    other = hub.as_student(two, [hub.python, "-m", "nbgrader", "fetch_feedback", PS, "--course", COURSE,
                                 "--student", one])
    got = list((hub.homes[two] / COURSE / PS / "feedback").glob("*/*.html"))
    assert len(got) == 1 and f"{scores[two]:g}" in re.search(
        r"Score:\s*([\d.]+)", got[0].read_text())[1], (other.stdout, other.stderr)


def test_per_user_inbound_folders_are_checked_by_name(tmp_path):
    """Kubernetes (one UID for all): each student's pod mounts its own hand-in folder;
    collect takes a folder's hand-ins that name its user and quarantines the others."""
    sys.path.insert(0, str(DEPLOY))
    try:
        from vrmath_exchange import OwnerCheckedCollect
    finally:
        sys.path.remove(str(DEPLOY))
    from nbgrader.coursedir import CourseDirectory
    from traitlets.config import Config

    course = tmp_path / COURSE
    (course / "inbound").mkdir(parents=True)
    mine = f"student1+{PS}+2026-01-01 10:00:00.000000 UTC+abc"
    forged = f"student2+{PS}+2026-01-01 10:00:01.000000 UTC+def"
    other = f"student1+ps2_euler_gimbal+2026-01-01 10:00:02.000000 UTC+ghi"
    for name in (mine, forged, other):
        (course / "inbound-by-user" / "student1" / name).mkdir(parents=True)
    cfg = Config()
    cfg.CourseDirectory.course_id = COURSE
    cfg.CourseDirectory.assignment_id = PS
    cfg.OwnerCheckedCollect.per_user_inbound = "inbound-by-user"
    cfg.OwnerCheckedCollect.check_uid = False
    collect = OwnerCheckedCollect(coursedir=CourseDirectory(config=cfg), config=cfg)
    collect.root = str(tmp_path)
    assert collect.quarantine_spoofed() == [forged]
    assert sorted(p.name for p in (course / "inbound").iterdir()) == [mine]
    assert sorted(p.name for p in (course / "quarantine").iterdir()) == [forged]
    # another assignment's hand-in waits for its own collect
    assert [p.name for p in (course / "inbound-by-user" / "student1").iterdir()] == [other]


def test_uid_check_quarantines_a_hand_in_owned_by_someone_else(tmp_path):
    """One account per student: the owner of a hand-in must be the student it names."""
    sys.path.insert(0, str(DEPLOY))
    try:
        from vrmath_exchange import OwnerCheckedCollect
    finally:
        sys.path.remove(str(DEPLOY))
    from nbgrader.coursedir import CourseDirectory
    from traitlets.config import Config

    course = tmp_path / COURSE
    good = f"student1+{PS}+2026-01-01 10:00:00.000000 UTC+abc"
    bad = f"student2+{PS}+2026-01-01 10:00:01.000000 UTC+def"
    for name in (good, bad):
        (course / "inbound" / name).mkdir(parents=True)    # both owned by this process
    cfg = Config()
    cfg.CourseDirectory.course_id = COURSE
    cfg.CourseDirectory.assignment_id = PS
    cfg.OwnerCheckedCollect.student_uids = {"student1": os.getuid(), "student2": os.getuid() + 1}
    collect = OwnerCheckedCollect(coursedir=CourseDirectory(config=cfg), config=cfg)
    collect.root = str(tmp_path)
    assert collect.quarantine_spoofed() == [bad]
    assert [p.name for p in (course / "inbound").iterdir()] == [good]
    # a student without an account at all is not trusted either
    cfg.OwnerCheckedCollect.student_uids = {}
    cfg.OwnerCheckedCollect.owner_template = "no-such-account-{student}"
    collect = OwnerCheckedCollect(coursedir=CourseDirectory(config=cfg), config=cfg)
    collect.root = str(tmp_path)
    assert collect.quarantine_spoofed() == [good]

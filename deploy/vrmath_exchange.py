"""nbgrader's filesystem exchange, with the hand-in's owner checked at collect time.

nbgrader's ``submit`` names a submission ``STUDENT+ASSIGNMENT+TIMESTAMP+RANDOM`` in the
course's ``inbound/`` folder and takes ``STUDENT`` from the command line if given
(``nbgrader submit --student someone_else``): the exchange trusts the client.  What the
client cannot choose is the Unix account that owns what it writes.  On a hub where every
student's server runs under an account of its own (The Littlest JupyterHub,
``LocalProcessSpawner``, ``SystemdSpawner``), :class:`OwnerCheckedCollect` therefore
compares each submission's owner with the account of the student it names, and moves a
submission that does not match into the course's ``quarantine/`` folder (mode 700, the
instructor's) instead of collecting it, with an error in the log naming the claimed
student and the real owner.  The claimed student's own, earlier, hand-in is collected as
usual.  ``inbound/`` is write-only for students with the sticky bit (nbgrader's own
modes), so nobody can read or remove another student's hand-in either.

Where every server runs under one UID (Kubernetes), owners say nothing.  There each
student's pod mounts a hand-in folder of its own as ``inbound/``
(``inbound-by-user/USERNAME`` on the shared volume, ``deploy/z2jh-values.yaml``), and
with ``per_user_inbound = "inbound-by-user"`` and ``check_uid = False`` the collect takes
the hand-ins from those folders, quarantining any whose name is not the folder's user.

Used by ``deploy/etc/jupyter/nbgrader_config.py``::

    c.ExchangeFactory.collect = "vrmath_exchange.OwnerCheckedCollect"
    c.OwnerCheckedCollect.owner_template = "jupyter-{student}"     # TLJH's account names
"""
from __future__ import annotations

import os
import pwd
import shutil

from nbgrader.exchange.default.collect import ExchangeCollect
from traitlets import Bool, Dict, Int, Unicode


class OwnerCheckedCollect(ExchangeCollect):
    """``ExchangeCollect`` that quarantines hand-ins not owned by the student they name."""

    owner_template = Unicode(
        "{student}",
        help="The Unix account of a student: 'jupyter-{student}' on The Littlest JupyterHub."
    ).tag(config=True)
    student_uids = Dict(
        key_trait=Unicode(), value_trait=Int(),
        help="Student ID -> UID, for accounts without a passwd entry (checked first)."
    ).tag(config=True)
    check_uid = Bool(
        True, help="Compare the owner's UID (one account per student)."
    ).tag(config=True)
    per_user_inbound = Unicode(
        "", help="Folder beside inbound/ with one hand-in folder per user (Kubernetes)."
    ).tag(config=True)
    quarantine_name = Unicode(
        "quarantine", help="Folder beside inbound/ that receives mismatched hand-ins."
    ).tag(config=True)

    def expected_uid(self, student: str) -> int | None:
        """The UID that a hand-in of ``student`` must have, or None if there is none."""
        if student in self.student_uids:
            return self.student_uids[student]
        try:
            return pwd.getpwnam(self.owner_template.format(student=student)).pw_uid
        except KeyError:
            return None

    def _hand_ins(self, folder: str):
        """(name, claimed student, path) of this assignment's hand-ins in ``folder``."""
        for name in sorted(os.listdir(folder)):
            parts = name.rsplit("+", 3)
            if len(parts) >= 3 and parts[1] == self.coursedir.assignment_id:
                yield name, parts[0], os.path.join(folder, name)

    def _quarantine(self, course: str, path: str, why: str) -> None:
        quarantine = os.path.join(course, self.quarantine_name)
        os.makedirs(quarantine, mode=0o700, exist_ok=True)
        shutil.move(path, os.path.join(quarantine, os.path.basename(path)))
        self.log.error("%s: not collected, moved to %s", why, quarantine)

    def quarantine_spoofed(self) -> list[str]:
        """Move every mismatched hand-in of this assignment out of the way (and, with
        ``per_user_inbound``, the others from the users' folders into ``inbound/``).

        Returns
        -------
        list of str
            The names of the hand-ins quarantined.
        """
        course = os.path.join(self.root, self.coursedir.course_id)
        inbound = os.path.join(course, "inbound")
        if not os.path.isdir(inbound):
            return []       # ExchangeCollect.init_src reports it
        moved = []
        if self.per_user_inbound:
            users = os.path.join(course, self.per_user_inbound)
            for user in sorted(os.listdir(users)) if os.path.isdir(users) else []:
                for name, claimed, path in self._hand_ins(os.path.join(users, user)):
                    if claimed == user:
                        shutil.move(path, os.path.join(inbound, name))
                    else:
                        self._quarantine(course, path, f"{name} claims to be handed in by "
                                         f"{claimed!r} but came from {user!r}'s folder")
                        moved.append(name)
        if self.check_uid:
            for name, claimed, path in self._hand_ins(inbound):
                owner = os.lstat(path).st_uid
                if owner != self.expected_uid(claimed):
                    self._quarantine(course, path, f"{name} claims to be handed in by "
                                     f"{claimed!r} but is owned by UID {owner} ({_account(owner)})")
                    moved.append(name)
        return moved

    def init_src(self) -> None:
        self.quarantined = self.quarantine_spoofed()
        super().init_src()


def _account(uid: int) -> str:
    try:
        return pwd.getpwuid(uid).pw_name
    except KeyError:
        return "no account"

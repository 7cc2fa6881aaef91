"""nbgrader settings of the class hub, for every server on it: the students' and the
formgrader's (deploy/jupyterhub_config.py puts this folder on their JUPYTER_CONFIG_PATH;
on The Littlest JupyterHub copy it, with deploy/vrmath_exchange.py, to
/opt/tljh/user/etc/jupyter/).

The course's own nbgrader_config.py (in the instructor's course folder) adds the
assignment folders and the grading rules on top of this.
"""
import os
import sys
from pathlib import Path

c = get_config()  # noqa: F821 (injected by traitlets)

# One exchange for the whole hub, one folder per course inside it
# (EXCHANGE/vrmath/{outbound,inbound,feedback}), as nbgrader's multi-course set-up asks.
c.Exchange.root = os.environ.get("VRMATH_EXCHANGE_DIR", "/srv/nbgrader/exchange")
c.Exchange.path_includes_course = True

# A student's courses come from the hub's groups (nbgrader-COURSE, formgrade-COURSE),
# asked with their server's own token.  The formgrader service (VRMATH_FORMGRADER is set
# in its environment) and an instructor's shell on the machine work on their own course
# folder: nbgrader's default (no course restriction) applies there.
if os.environ.get("JUPYTERHUB_API_TOKEN") and not os.environ.get("VRMATH_FORMGRADER"):
    from nbgrader.auth import JupyterHubAuthPlugin
    c.Authenticator.plugin_class = JupyterHubAuthPlugin

# Collect checks who handed in what (see deploy/vrmath_exchange.py).
_here = Path(__file__).resolve().parent
for _d in (_here, _here.parents[1]):           # beside this file, or deploy/ in the repo
    if (_d / "vrmath_exchange.py").is_file():
        sys.path.insert(0, str(_d))
        break
c.ExchangeFactory.collect = "vrmath_exchange.OwnerCheckedCollect"
c.ExchangeCollect.check_owner = False          # replaced by the stricter check above
c.OwnerCheckedCollect.owner_template = os.environ.get("VRMATH_ACCOUNT_TEMPLATE", "{student}")

# Zero to JupyterHub (helm chart `jupyterhub`) values for a vrmath class: the same groups,
# roles, exchange and formgrader as deploy/jupyterhub_config.py, on Kubernetes.
#   helm upgrade --install vrmath jupyterhub/jupyterhub -f deploy/z2jh-values.yaml
# Replace the REGISTRY, TAG, NFS and PASSWORD placeholders; deploy/README.md explains.
hub:
  config:
    Authenticator:
      admin_users: [alice]                       # instructors
      allowed_users: [alice, bob-ta, student1, student2]   # or your SSO's groups
    JupyterHub:
      concurrent_spawn_limit: 20
  loadRoles:
    nbgrader-vrmath:
      groups: [nbgrader-vrmath]
      scopes: ["list:services", "read:services!service=vrmath"]
    formgrade-vrmath:
      groups: [formgrade-vrmath]
      scopes: ["list:services", "read:services!service=vrmath", "access:services!service=vrmath"]
    server:
      scopes: ["users:activity!user", "access:servers!server", "read:users:name!user",
               "read:users:groups!user", "list:services", "read:services!service=vrmath"]
  extraConfig:
    vrmath-groups: |
      c.JupyterHub.load_groups = {
          "nbgrader-vrmath": {"users": ["alice", "student1", "student2"]},
          "formgrade-vrmath": {"users": ["alice", "bob-ta"]},
      }
  services:
    # The formgrader runs in a pod of its own (a Deployment with the course folder and
    # the exchange volume, command `jupyterhub-singleuser`, JUPYTERHUB_* service
    # variables, VRMATH_FORMGRADER=1); the hub only routes to it.
    vrmath:
      url: http://vrmath-formgrader:9999
      oauth_no_confirm: true
      apiToken: CHANGE-ME-32-HEX-CHARACTERS

singleuser:
  # Built by repo2docker from the student release (make release), never from the repository.
  image:
    name: REGISTRY/vrmath-course
    tag: TAG
  defaultUrl: /lab
  memory:
    limit: 1.5G        # a lecture kernel with scenes ~0.5 GB + JupyterLab ~0.15 GB, and room
    guarantee: 0.8G
  cpu:
    limit: 2
    guarantee: 0.2     # scenes render in software: ~1 core per 4-6 students moving sliders
  extraEnv:
    VRMATH_EXCHANGE_DIR: /srv/nbgrader/exchange
    VTK_DEFAULT_OPENGL_WINDOW: vtkOSOpenGLRenderWindow
    # the image's postBuild installed the hub's nbgrader settings (binder/jupyter/);
    # one UID for everyone: the collect takes hand-ins by folder, not by owner
    VRMATH_ACCOUNT_TEMPLATE: "{student}"
  storage:
    extraVolumes:
      - name: exchange
        persistentVolumeClaim:
          claimName: nbgrader-exchange           # ReadWriteMany: NFS, CephFS, EFS, Filestore
    extraVolumeMounts:
      # Every pod runs as the same UID, so the owner check of deploy/vrmath_exchange.py
      # cannot tell students apart: students get outbound/ and feedback/ read-only and a
      # hand-in folder of their own; the formgrader pod mounts the whole exchange.
      - name: exchange
        mountPath: /srv/nbgrader/exchange/vrmath/outbound
        subPath: vrmath/outbound
        readOnly: true
      - name: exchange
        mountPath: /srv/nbgrader/exchange/vrmath/feedback
        subPath: vrmath/feedback
        readOnly: true
      - name: exchange
        mountPath: /srv/nbgrader/exchange/vrmath/inbound
        subPath: "vrmath/inbound-by-user/{username}"

cull:
  enabled: true
  timeout: 3600

# The formgrader's nbgrader_config.py names the PostgreSQL gradebook:
#   VRMATH_GRADEBOOK_URL=postgresql+psycopg2://vrmath:PASSWORD@postgres/vrmath
# (a managed database or the bitnami/postgresql chart; sqlite must not sit on NFS).

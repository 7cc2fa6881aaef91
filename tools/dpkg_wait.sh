# wait_for_dpkg: return once no other apt or dpkg holds the package locks, saying every
# 30 s that it waits; give up after 30 minutes.  Sourced by tools/bootstrap.sh.
# DPKG_LOCKS overrides the lock files (tests/test_package.py uses its own).
read -r -a dpkg_locks <<<"${DPKG_LOCKS:-/var/lib/dpkg/lock-frontend /var/lib/dpkg/lock /var/lib/apt/lists/lock}"
wait_for_dpkg() {
    local waited=0
    while ! "${PY:-python3}" - "${dpkg_locks[@]}" <<'PYEOF'
import fcntl, sys
for path in sys.argv[1:]:
    try:
        with open(path, "a") as f:          # apt and dpkg take fcntl locks on these
            fcntl.lockf(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except (FileNotFoundError, PermissionError):
        continue                            # not root: apt's own Lock::Timeout waits
    except OSError:
        sys.exit(1)
PYEOF
    do
        [ $((waited % 30)) -eq 0 ] && echo "bootstrap: another package manager holds the dpkg lock; waiting (${waited}s)"
        sleep "${DPKG_WAIT_STEP:-5}"; waited=$((waited + ${DPKG_WAIT_STEP:-5}))
        if [ "$waited" -ge 1800 ]; then
            echo "bootstrap: the dpkg lock was held for 30 minutes; giving up" >&2; exit 1
        fi
    done
}

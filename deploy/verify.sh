#!/usr/bin/env bash
# deploy/verify.sh: checks the bilateral systemd units with `systemd-analyze verify`.
#
#   bash deploy/verify.sh            # exit 0: every unit (and the driver drop-in) verifies clean
#
# Works on a fresh Debian/Ubuntu machine or container without a running systemd: installs the
# systemd package if systemd-analyze is missing (with sudo unless root). verify refuses units
# whose Exec*= programs do not exist, so the units are checked inside a throwaway root
# (--root=): the units in its /etc/systemd/system, stub executables at the paths they name, a
# copy of the distribution's own units (sysinit.target, basic.target, … the default
# dependencies) and passwd/group entries for user bilateral. The units themselves are
# verified unmodified. systemd releases whose verify ignores --root (older than 250) get the
# same check on copies whose program paths point into the throwaway root.
#
# systemd-analyze exits 0 even after "Unknown key" or "Failed to parse" warnings, so any
# output at all, apart from a few lines known to come from running in a container, fails.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
units=(
    bilateral.target
    bilateral-session.service
    bilateral-recorder.service
    bilateral-inference.service
    bilateral-controller.service
    bilateral-hardware.service
)
dropin_example="$here/hardware-driver.conf.example"

say() { printf 'verify: %s\n' "$*"; }
die() {
    printf 'verify: FAILED: %s\n' "$*" >&2
    exit 1
}

# --- systemd-analyze -----------------------------------------------------------------------
if ! command -v systemd-analyze > /dev/null 2>&1; then
    say "systemd-analyze missing: installing the systemd package"
    sudo=()
    if [ "$(id -u)" -ne 0 ]; then
        command -v sudo > /dev/null 2>&1 || die "systemd-analyze is missing and sudo is not available"
        sudo=(sudo)
    fi
    command -v apt-get > /dev/null 2>&1 || die "systemd-analyze is missing and apt-get is not available"
    export DEBIAN_FRONTEND=noninteractive
    "${sudo[@]}" apt-get update -qq
    "${sudo[@]}" apt-get install -y -qq --no-install-recommends systemd > /dev/null
    command -v systemd-analyze > /dev/null 2>&1 || die "installing systemd did not provide systemd-analyze"
fi
version=$(systemd-analyze --version | sed -n '1s/^systemd \([0-9]*\).*/\1/p')
[ -n "$version" ] || die "cannot read the systemd version from: $(systemd-analyze --version | head -n 1)"
say "systemd $version"

for f in "${units[@]}"; do
    [ -f "$here/$f" ] || die "missing deploy/$f"
done

# --- the throwaway root --------------------------------------------------------------------
root=$(mktemp -d "${TMPDIR:-/tmp}/bilateral-verify.XXXXXX")
trap 'rm -rf -- "$root"' EXIT
unitdir="$root/etc/systemd/system"
mkdir -p "$unitdir" "$root/etc/bilateral"

# The distribution's units, where this systemd looks for them (merged /usr or not).
copied=0
for d in /usr/lib/systemd/system /lib/systemd/system; do
    if [ -d "$d" ] && [ ! -L "$d" ] && [ ! -e "$root$d" ]; then
        mkdir -p "$root$d"
        cp -a "$d/." "$root$d/"
        copied=1
    fi
done
[ "$copied" = 1 ] || die "no /usr/lib/systemd/system or /lib/systemd/system on this machine"

for f in "${units[@]}"; do
    cp "$here/$f" "$unitdir/$f"
done
cp "$here/bilateral.env" "$root/etc/bilateral/bilateral.env"
cp "$here/iceoryx2.toml" "$root/etc/bilateral/iceoryx2.toml"
printf 'bilateral:x:990:990:bilateral realtime services:/var/lib/bilateral:/usr/sbin/nologin\n' > "$root/etc/passwd"
printf 'bilateral:x:990:\n' > "$root/etc/group"

# Every program an Exec*= line of a unit or of the drop-in names ("-", "@", "+", "!", ":"
# prefixes stripped), as an executable stub in the root; the session script is the real one.
programs() {
    sed -n 's/^Exec[A-Za-z]*=[-@+!:]*\([^[:space:]]\{1,\}\).*/\1/p' "$@" | sort -u
}
mapfile -t progs < <(programs "${units[@]/#/$here/}" "$dropin_example")
[ "${#progs[@]}" -gt 0 ] || die "found no Exec*= programs in the units"
for p in "${progs[@]}"; do
    case "$p" in
        /*) ;;
        *) die "Exec*= program '$p' is not an absolute path" ;;
    esac
    mkdir -p "$root$(dirname "$p")"
    if [ "$p" = /usr/local/lib/bilateral/bilateral-new-session ]; then
        install -m 0755 "$here/bilateral-new-session" "$root$p"
    else
        printf '#!/bin/sh\nexit 0\n' > "$root$p"
        chmod 0755 "$root$p"
    fi
done

# --- verify ----------------------------------------------------------------------------------
flags=()
help=$(systemd-analyze --help 2>&1 || true)
case "$help" in *--man*) flags+=(--man=no) ;; esac
case "$help" in *--generators*) flags+=(--generators=no) ;; esac

# Lines some systemd versions print when they run in a container without a running systemd;
# they say nothing about the units. Anything else fails the check.
noise='Failed to (turn off SO_PASSRIGHTS on user lookup socket|enable SO_PASSCRED on handoff timestamp socket)'

run_verify() { # label, systemd-analyze arguments…
    local label=$1 out rc bad
    shift
    set +e
    out=$(env -u XDG_RUNTIME_DIR SYSTEMD_LOG_COLOR=0 SYSTEMD_PAGER=cat \
        systemd-analyze verify "${flags[@]}" "$@" 2>&1)
    rc=$?
    set -e
    bad=$(printf '%s\n' "$out" | grep -Ev "$noise" | grep -v '^[[:space:]]*$' || true)
    if [ "$rc" -ne 0 ] || [ -n "$bad" ]; then
        printf '%s\n' "$out" >&2
        die "$label: systemd-analyze verify exited $rc with the output above"
    fi
    if [ -n "$out" ]; then
        say "$label: ignored environment noise:"
        printf '    %s\n' "$out"
    fi
    say "$label: OK"
}

# BILATERAL_VERIFY_COPIES=1 forces the copies (to test that path on a newer systemd).
if [ "$version" -ge 250 ] && [ "${BILATERAL_VERIFY_COPIES:-0}" != 1 ]; then
    run_verify "units" --root="$root" "${units[@]}"
    # The same with the real-driver drop-in applied to the hardware unit.
    mkdir -p "$unitdir/bilateral-hardware.service.d"
    cp "$dropin_example" "$unitdir/bilateral-hardware.service.d/driver.conf"
    run_verify "hardware with the driver drop-in" --root="$root" bilateral-hardware.service
else
    # verify ignores --root here: check copies whose program paths point into the root.
    copies="$root/copies"
    mkdir -p "$copies"
    for f in "${units[@]}"; do
        sed "s#^\(Exec[A-Za-z]*=[-@+!:]*\)/#\1$root/#" "$here/$f" > "$copies/$f"
    done
    run_verify "units" "${units[@]/#/$copies/}"
    mkdir -p "$copies/bilateral-hardware.service.d"
    sed "s#^\(Exec[A-Za-z]*=[-@+!:]*\)/#\1$root/#" "$dropin_example" \
        > "$copies/bilateral-hardware.service.d/driver.conf"
    run_verify "hardware with the driver drop-in" "$copies/bilateral-hardware.service"
fi

# --- what systemd-analyze does not check: the design's invariants ------------------------------
# value UNIT KEY: the last value of KEY in deploy/UNIT (empty if unset).
value() { sed -n "s/^$2=//p" "$here/$1" | tail -n 1; }
lint_fail=0
lint() { # message, when the check failed
    printf 'verify: lint: %s\n' "$1" >&2
    lint_fail=1
}
# A dependency on a bilateral unit that does not exist is silently ignored by systemd.
for f in "${units[@]}"; do
    while read -r dep; do
        case " ${units[*]} " in
            *" $dep "*) ;;
            *) lint "$f names $dep, which is not one of the deploy/ units" ;;
        esac
    done < <(grep -E '^(Wants|Requires|BindsTo|PartOf|After|Before|WantedBy)=' "$here/$f" |
        grep -oE 'bilateral[-a-z]*\.(service|target)' | sort -u)
done
processes=(bilateral-recorder.service bilateral-inference.service bilateral-controller.service bilateral-hardware.service)
for f in bilateral-session.service "${processes[@]}"; do
    [ "$(value "$f" User)" = bilateral ] || lint "$f: User= is not bilateral"
    [ "$(value "$f" Group)" = bilateral ] || lint "$f: Group= is not bilateral"
    [ "$(value "$f" UMask)" = 0007 ] || lint "$f: UMask= is not 0007"
    [ "$(value "$f" PartOf)" = bilateral.target ] || lint "$f: not PartOf=bilateral.target"
    grep -qE '^(RemoveIPC|DynamicUser|RestrictRealtime|PrivateIPC)=yes' "$here/$f" &&
        lint "$f: sets RemoveIPC/DynamicUser/RestrictRealtime/PrivateIPC, which break shared memory or SCHED_FIFO"
done
for f in bilateral-session.service "${processes[@]}"; do
    [ "$(value "$f" BindPaths)" = /run/bilateral/iceoryx2:/tmp/iceoryx2 ] ||
        lint "$f: does not bind the shared iceoryx2 root over /tmp/iceoryx2"
    [ "$(value "$f" RuntimeDirectoryPreserve)" = yes ] ||
        lint "$f: RuntimeDirectoryPreserve=yes missing (stopping it would delete the others' iceoryx2 root)"
    grep -q '^PrivateDevices=yes' "$here/$f" && lint "$f: PrivateDevices=yes hides /dev/shm"
    grep -q '^EnvironmentFile=-/etc/bilateral/bilateral.env$' "$here/$f" || lint "$f: no EnvironmentFile"
    grep -q '^EnvironmentFile=-/run/bilateral/session.env$' "$here/$f" ||
        lint "$f: does not read the session's prefix from /run/bilateral/session.env"
done
for f in "${processes[@]}"; do
    [ "$(value "$f" Type)" = notify ] || lint "$f: not Type=notify"
done
for f in bilateral-inference.service bilateral-controller.service bilateral-hardware.service; do
    [ "$(value "$f" CPUSchedulingPolicy)" = fifo ] || lint "$f: not CPUSchedulingPolicy=fifo"
    [ "$(value "$f" LimitMEMLOCK)" = infinity ] || lint "$f: not LimitMEMLOCK=infinity"
    [ -n "$(value "$f" WatchdogSec)" ] || lint "$f: no WatchdogSec="
    [ "$(value "$f" LimitRTPRIO)" = "$(value "$f" CPUSchedulingPriority)" ] ||
        lint "$f: LimitRTPRIO= differs from CPUSchedulingPriority="
done
prio() { value "bilateral-$1.service" CPUSchedulingPriority; }
if ! [ "$(prio controller)" -gt "$(prio hardware)" ] || ! [ "$(prio hardware)" -gt "$(prio inference)" ]; then
    lint "priorities must be controller > hardware > inference (are $(prio controller), $(prio hardware), $(prio inference))"
fi
[ "$(value bilateral-controller.service BindsTo)" = bilateral-hardware.service ] ||
    lint "the controller must be BindsTo=bilateral-hardware.service"
[ "$(value bilateral-inference.service BindsTo)" = bilateral-controller.service ] ||
    lint "the inference must be BindsTo=bilateral-controller.service"
grep -qE '^(Requires|BindsTo)=.*bilateral-(controller|hardware)' "$here/bilateral-recorder.service" &&
    lint "the recorder must not Require/BindsTo the controller or hardware (a restart would truncate samples.npy)"
grep -qE '^(Requires|BindsTo|PartOf)=.*bilateral-controller' "$here/bilateral-hardware.service" &&
    lint "the hardware must not depend on the controller (it keeps running, watchdog on, when the controller restarts)"
# iceoryx2.toml: valid TOML whose root path is the folder the units bind (python3 ≥ 3.11).
if command -v python3 > /dev/null 2>&1 && python3 -c 'import tomllib' 2> /dev/null; then
    root_path=$(python3 -c 'import sys, tomllib; print(tomllib.load(open(sys.argv[1], "rb"))["global"]["root-path"])' \
        "$here/iceoryx2.toml") || lint "iceoryx2.toml does not parse, or has no [global] root-path"
    [ "${root_path:-}" = /run/bilateral/iceoryx2/ ] ||
        lint "iceoryx2.toml: root-path is '${root_path:-}', not /run/bilateral/iceoryx2/ (the units' shared folder)"
fi
[ "$lint_fail" = 0 ] || die "lint: the units break the design (see above)"
say "lint: OK"

# --- the shell scripts, where shellcheck is installed ----------------------------------------
if command -v shellcheck > /dev/null 2>&1; then
    shellcheck "$here/install.sh" "$here/verify.sh" "$here/bilateral-new-session"
    say "shellcheck: OK"
else
    say "shellcheck not installed: scripts not linted"
fi
say "all bilateral units verify clean"

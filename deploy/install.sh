#!/usr/bin/env bash
# deploy/install.sh: installs the bilateral realtime system as systemd services on a lab PC.
#
#   cargo build --release --bins          # first, as your own user
#   sudo deploy/install.sh                # install or update (idempotent)
#   deploy/install.sh --dry-run           # print what it would do, change nothing
#   sudo deploy/install.sh --uninstall    # remove programs, units and limits; keep the user,
#                                         # /etc/bilateral and the recorded runs
#   sudo deploy/install.sh --uninstall --purge   # also those (recorded data included!)
#
# Installs: the binaries from target/release to /usr/local/bin, the units to
# /etc/systemd/system, bilateral.env, the system configuration (bilateral.example.toml as
# bilateral.toml) and iceoryx2.toml to /etc/bilateral/ (an existing bilateral.env or
# bilateral.toml is kept; the shipped one goes next to it as ….dist), the session
# helper to /usr/local/lib/bilateral/, this folder's README to /usr/local/share/doc/bilateral/,
# /etc/security/limits.d/bilateral.conf, and the system user and group bilateral (no login
# shell, home /var/lib/bilateral). Nothing is enabled or started.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")

bin_dir=/usr/local/bin
lib_dir=/usr/local/lib/bilateral
doc_dir=/usr/local/share/doc/bilateral
unit_dir=/etc/systemd/system
conf_dir=/etc/bilateral
state_dir=/var/lib/bilateral
run_dir=/run/bilateral
limits_file=/etc/security/limits.d/bilateral.conf
user=bilateral
group=bilateral

required_bins=(bilateral-sim bilateral-controller bilateral-recorder)
optional_bins=(bilateral-inference bilateral)
all_bins=("${required_bins[@]}" "${optional_bins[@]}")
units=(
    bilateral.target
    bilateral-session.service
    bilateral-recorder.service
    bilateral-inference.service
    bilateral-controller.service
    bilateral-hardware.service
)

dry_run=0
mode=install
purge=0
build_dir="$repo/target/release"
ort_library=""
ort_dir=/usr/local/lib/bilateral/onnxruntime

usage() {
    sed -n '2,16s/^# \{0,1\}//p' "${BASH_SOURCE[0]}"
    printf '\nOptions: --dry-run, --uninstall, --purge (with --uninstall), --bin-dir DIR (built\n'
    printf 'binaries, default %s), --ort-library FILE (libonnxruntime.so.*, default: the one\n' "$build_dir"
    printf 'onnx/setup.sh put in the repository .venv), -h/--help.\n'
}

while [ $# -gt 0 ]; do
    case "$1" in
        --dry-run | -n) dry_run=1 ;;
        --uninstall) mode=uninstall ;;
        --purge) purge=1 ;;
        --bin-dir)
            [ $# -ge 2 ] || { echo "install.sh: --bin-dir needs a folder" >&2; exit 2; }
            build_dir=$2
            shift
            ;;
        --ort-library)
            [ $# -ge 2 ] || { echo "install.sh: --ort-library needs a file" >&2; exit 2; }
            ort_library=$2
            shift
            ;;
        -h | --help) usage; exit 0 ;;
        *) echo "install.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
    shift
done
if [ "$purge" = 1 ] && [ "$mode" != uninstall ]; then
    echo "install.sh: --purge only goes with --uninstall" >&2
    exit 2
fi
if [ "$dry_run" = 0 ] && [ "$(id -u)" -ne 0 ]; then
    echo "install.sh: needs root (sudo $0 $*), or --dry-run to see what it would do" >&2
    exit 1
fi

say() { printf '%s\n' "$*"; }
# Runs a command, or prints it in a dry run.
run() {
    if [ "$dry_run" = 1 ]; then
        printf '[dry-run]'
        printf ' %q' "$@"
        printf '\n'
    else
        "$@"
    fi
}
systemd_running() { [ -d /run/systemd/system ] && command -v systemctl > /dev/null 2>&1; }

# install_file MODE SRC DST: copies SRC to DST (root-owned) unless DST already has that content
# and mode.
install_file() {
    local mode=$1 src=$2 dst=$3
    if [ -f "$dst" ] && cmp -s "$src" "$dst" && [ "$(stat -c %a "$dst")" = "${mode#0}" ]; then
        say "unchanged  $dst"
        return
    fi
    say "install    $dst"
    run install -D -m "$mode" -o root -g root "$src" "$dst"
}

remove_path() {
    if [ -e "$1" ] || [ -L "$1" ]; then
        say "remove     $1"
        run rm -rf -- "$1"
    fi
}

nologin_shell() {
    local s
    for s in /usr/sbin/nologin /sbin/nologin; do
        if [ -x "$s" ]; then
            printf '%s' "$s"
            return
        fi
    done
    printf '/bin/false'
}

ensure_user() {
    if getent group "$group" > /dev/null; then
        say "exists     group $group"
    else
        say "create     group $group"
        run groupadd --system "$group"
    fi
    if getent passwd "$user" > /dev/null; then
        say "exists     user $user"
    else
        say "create     user $user (system, no login shell, home $state_dir)"
        run useradd --system --gid "$group" --home-dir "$state_dir" --no-create-home \
            --shell "$(nologin_shell)" --comment "bilateral realtime services" "$user"
    fi
}

ensure_dir() { # MODE OWNER:GROUP PATH
    local mode=$1 owner=$2 path=$3
    if [ -d "$path" ] && [ "$(stat -c '%a %U:%G' "$path")" = "${mode#0} $owner" ]; then
        say "unchanged  $path/"
        return
    fi
    say "directory  $path/ ($mode $owner)"
    run install -d -m "$mode" -o "${owner%%:*}" -g "${owner##*:}" "$path"
}

# The ONNX Runtime library bilateral-inference loads (ORT_DYLIB_PATH in its unit): from
# --ort-library, else from the wheel `bash onnx/setup.sh` installed into the repository's .venv.
install_onnxruntime() {
    local lib=$ort_library f
    if [ -z "$lib" ]; then
        for f in "$repo"/.venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.*; do
            if [ -f "$f" ]; then
                lib=$f
                break
            fi
        done
    fi
    if [ -z "$lib" ] || [ ! -f "$lib" ]; then
        say "skip       $ort_dir/ (no ONNX Runtime library: bash onnx/setup.sh, or --ort-library FILE)"
        return
    fi
    install_file 0644 "$lib" "$ort_dir/${lib##*/}"
    local providers
    providers="$(dirname "$lib")/libonnxruntime_providers_shared.so"
    if [ -f "$providers" ]; then
        install_file 0644 "$providers" "$ort_dir/libonnxruntime_providers_shared.so"
    fi
    if [ "$(readlink "$ort_dir/libonnxruntime.so" 2> /dev/null)" = "${lib##*/}" ]; then
        say "unchanged  $ort_dir/libonnxruntime.so -> ${lib##*/}"
    else
        say "link       $ort_dir/libonnxruntime.so -> ${lib##*/}"
        run ln -sfn "${lib##*/}" "$ort_dir/libonnxruntime.so"
    fi
}

# Installs deploy/$1 as $conf_dir/$2 unless the lab has edited that file; the shipped version
# always lands next to it as $2.dist.
install_kept() {
    install_file 0644 "$here/$1" "$conf_dir/$2.dist"
    if [ -e "$conf_dir/$2" ]; then
        if cmp -s "$here/$1" "$conf_dir/$2"; then
            say "unchanged  $conf_dir/$2"
        else
            say "keep       $conf_dir/$2 (your edits; compare with $2.dist)"
        fi
    else
        install_file 0644 "$here/$1" "$conf_dir/$2"
    fi
}

do_install() {
    local b f missing=()
    for f in "${units[@]}" bilateral-new-session bilateral.env bilateral.example.toml iceoryx2.toml limits-bilateral.conf \
        README.md hardware-driver.conf.example; do
        [ -f "$here/$f" ] || missing+=("deploy/$f")
    done
    if [ "${#missing[@]}" -gt 0 ]; then
        echo "install.sh: incomplete checkout, missing: ${missing[*]}" >&2
        exit 1
    fi
    for b in "${required_bins[@]}"; do
        [ -x "$build_dir/$b" ] || missing+=("$b")
    done
    if [ "${#missing[@]}" -gt 0 ]; then
        echo "install.sh: not built in $build_dir: ${missing[*]} (run: cargo build --release --bins)" >&2
        exit 1
    fi

    ensure_user

    for b in "${all_bins[@]}"; do
        if [ -x "$build_dir/$b" ]; then
            install_file 0755 "$build_dir/$b" "$bin_dir/$b"
        else
            say "skip       $bin_dir/$b (not built yet)"
        fi
    done
    install_file 0755 "$here/bilateral-new-session" "$lib_dir/bilateral-new-session"
    install_onnxruntime

    local u
    for u in "${units[@]}"; do
        install_file 0644 "$here/$u" "$unit_dir/$u"
    done

    ensure_dir 0755 root:root "$conf_dir"
    install_file 0644 "$here/iceoryx2.toml" "$conf_dir/iceoryx2.toml"
    install_kept bilateral.env bilateral.env
    install_kept bilateral.example.toml bilateral.toml

    install_file 0644 "$here/limits-bilateral.conf" "$limits_file"
    install_file 0644 "$here/README.md" "$doc_dir/README.md"
    install_file 0644 "$here/hardware-driver.conf.example" "$doc_dir/hardware-driver.conf.example"

    # The state folder exists before the first run so models can be put in place; the units'
    # StateDirectory= keeps it bilateral:bilateral 0770.
    ensure_dir 0770 "$user:$group" "$state_dir"
    ensure_dir 0770 "$user:$group" "$state_dir/models"

    if systemd_running; then
        say "reload     systemd units"
        run systemctl daemon-reload
    else
        say "note       systemd is not running here: units take effect when it is"
    fi

    local who=${SUDO_USER:-your-user} cpus
    cpus=$(nproc --all 2> /dev/null || echo 0)
    local done_word=Installed
    [ "$dry_run" = 0 ] || done_word="Dry run over (nothing was changed)"
    cat << EOF

$done_word. Next steps (details: $doc_dir/README.md):
  1. Let yourself read the recorded runs and use realtime limits by hand, then log in again:
       sudo usermod -aG $group $who
  2. Choose the task and the trial length in $conf_dir/bilateral.env, the processes' settings
     in $conf_dir/bilateral.toml.
  3. Isolate cores 2 and 3 for the hardware and the controller (kernel command line:
       isolcpus=2,3 nohz_full=2,3 rcu_nocbs=2,3 irqaffinity=0,1) and reboot; a PREEMPT_RT
       kernel is recommended (Debian/Ubuntu: linux-image-rt-amd64 / linux-realtime).
  4. Run:   sudo systemctl start bilateral.target
     Watch: journalctl -u 'bilateral-*' -f
     Data:  $state_dir/current/  (one folder per run in $state_dir/runs/)
     Next run: sudo systemctl restart bilateral.target
  5. Autonomous runs: put the model in $state_dir/models/, then
       sudo systemctl enable bilateral-inference.service
EOF
    if [ "$cpus" -lt 4 ]; then
        say "WARNING: this machine has $cpus CPUs; the units pin to cores 1, 2 and 3 (CPUAffinity=)."
        say "         Change them with drop-ins before starting (README: isolating a core)."
    fi
    if [ ! -x "$build_dir/bilateral-inference" ]; then
        say "NOTE: bilateral-inference is not built yet; bilateral-inference.service cannot start until it is installed."
    fi
}

do_uninstall() {
    if systemd_running; then
        say "stop       bilateral units"
        run systemctl disable --now bilateral.target bilateral-inference.service || true
        run systemctl stop "${units[@]}" || true
    fi
    local b u
    for u in "${units[@]}"; do
        remove_path "$unit_dir/$u"
    done
    for b in "${all_bins[@]}"; do
        remove_path "$bin_dir/$b"
    done
    remove_path "$lib_dir"
    remove_path "$doc_dir"
    remove_path "$limits_file"
    if [ "$purge" = 1 ]; then
        remove_path "$unit_dir/bilateral-hardware.service.d"
        remove_path "$conf_dir"
        remove_path "$state_dir"
        remove_path "$run_dir"
        local f
        for f in /dev/shm/bilateral_*; do
            if [ -e "$f" ]; then
                remove_path "$f"
            fi
        done
        if getent passwd "$user" > /dev/null; then
            say "delete     user $user"
            run userdel "$user"
        fi
        if getent group "$group" > /dev/null; then
            say "delete     group $group"
            run groupdel "$group"
        fi
    else
        say "kept       user $user, $conf_dir, $state_dir (recorded runs) and any drop-ins in"
        say "           $unit_dir/bilateral-*.service.d; --uninstall --purge removes them"
    fi
    if systemd_running; then
        run systemctl daemon-reload
        run systemctl reset-failed "${units[@]}" 2> /dev/null || true
    fi
    if [ "$dry_run" = 1 ]; then say "Dry run over (nothing was changed)."; else say "Uninstalled."; fi
}

if [ "$dry_run" = 1 ]; then
    say "Dry run: nothing is changed."
fi
case "$mode" in
    install) do_install ;;
    uninstall) do_uninstall ;;
esac

#!/usr/bin/env bash
# Make this machine ready for the container test (`make test-container`) and for users of
# docker/compose.yaml who cannot pull images: a running Docker engine, Compose v2, a base
# image made from Debian's packages, and the image of the chosen flavour built through the
# compose file. Each phase is skipped when its result is already there (a second run on one
# machine takes seconds) and prints how long it took.
#
#   docker/provision.sh                 every phase: engine compose base image
#   docker/provision.sh engine compose  only these
#
# Installing and starting the engine needs root (apt-get, dockerd); the other phases need
# only access to a running engine. Variables (defaults in brackets):
#   HSV_FLAVOUR         image flavour to build [pypi]; ros needs ros:jazzy-ros-base pulled
#   HSV_BASE_IMAGE      base of the pypi flavour [hsv-base:bookworm, made here by debootstrap]
#   HSV_UID, HSV_GID    ids of the image's user [yours; 1000 when you are root]
#   HSV_CACHE           Go module and build caches, debootstrap's tree [/var/cache/hsv-container
#                       as root, else ~/.cache/hsv-container]
#   HSV_DEBIAN_MIRROR   [http://deb.debian.org/debian]
#   HSV_DOCKERD_LOG     [/var/log/hsv-dockerd.log]
set -euo pipefail

cd "$(dirname "$0")/.."

# Compose v2: Debian packages it from trixie (13) on, a Go program linked only against glibc
# (>= 2.34; bookworm has 2.36), so its binary runs here; built from source when that fails.
COMPOSE_SUITE=trixie
COMPOSE_MODULE=github.com/docker/compose/v5
COMPOSE_VERSION=v5.6.0
BASE_IMAGE_NAME=hsv-base:bookworm
BASE_SUITE=bookworm
BASE_PACKAGES=python3,python3-venv,ca-certificates
HOST_CA_BUNDLE=/etc/ssl/certs/ca-certificates.crt

export HSV_FLAVOUR=${HSV_FLAVOUR:-pypi}
export HSV_BASE_IMAGE=${HSV_BASE_IMAGE:-$BASE_IMAGE_NAME}
if [ "$(id -u)" = 0 ]; then
  default_cache=/var/cache/hsv-container
  # Root's ids would give the containers root: keep the image's unprivileged default.
  export HSV_UID=${HSV_UID:-1000} HSV_GID=${HSV_GID:-1000}
else
  default_cache=${XDG_CACHE_HOME:-$HOME/.cache}/hsv-container
  HSV_UID=${HSV_UID:-$(id -u)}
  HSV_GID=${HSV_GID:-$(id -g)}
  export HSV_UID HSV_GID
fi
CACHE=${HSV_CACHE:-$default_cache}
DEBIAN_MIRROR=${HSV_DEBIAN_MIRROR:-http://deb.debian.org/debian}
DOCKERD_LOG=${HSV_DOCKERD_LOG:-/var/log/hsv-dockerd.log}

say() { echo "provision: $*" >&2; }
fail() {
  say "error: $*"
  exit 1
}

# retry N COMMAND...: the registries and the engine's start can be slow or flaky.
retry() {
  local attempts=$1 attempt=1
  shift
  until "$@"; do
    if [ "$attempt" -ge "$attempts" ]; then
      return 1
    fi
    say "attempt $attempt of $attempts failed: $*; again in $((attempt * 10)) s"
    sleep $((attempt * 10))
    attempt=$((attempt + 1))
  done
}

need_root() {
  [ "$(id -u)" = 0 ] || fail "$1 needs root (run as root, or $2)"
}

apt_install() {
  DEBIAN_FRONTEND=noninteractive retry 3 apt-get install -y -q --no-install-recommends "$@"
}

apt_updated=false
apt_update_once() {
  if [ "$apt_updated" = false ]; then
    retry 3 apt-get update -q
    apt_updated=true
  fi
}

engine_ready() { docker info > /dev/null 2>&1; }

wait_for_engine() {
  local seconds=$1 pid=$2
  for _ in $(seq "$seconds"); do
    engine_ready && return 0
    kill -0 "$pid" 2> /dev/null || return 1
    sleep 1
  done
  return 1
}

start_dockerd() {
  # Own session, every stream to the log: it outlives this script and holds no terminal or
  # pipe of its caller (CI waits for those to close).
  setsid dockerd "$@" < /dev/null >> "$DOCKERD_LOG" 2>&1 &
  local pid=$!
  if wait_for_engine 90 "$pid"; then
    return 0
  fi
  kill "$pid" 2> /dev/null || true
  wait "$pid" 2> /dev/null || true
  return 1
}

phase_engine() {
  if engine_ready; then
    say "engine: running ($(docker info --format '{{.ServerVersion}}, storage {{.Driver}}'))"
    return
  fi
  if ! command -v dockerd > /dev/null; then
    need_root "installing the Docker engine" "install Docker and add yourself to the docker group"
    say "engine: installing Debian's docker.io"
    apt_update_once
    apt_install docker.io
  fi
  if ! command -v docker > /dev/null; then
    fail "no docker command line after installing docker.io"
  fi
  if [ -S /var/run/docker.sock ] && [ "$(id -u)" != 0 ]; then
    fail "the engine does not answer on /var/run/docker.sock: start it, or ask for access (docker group)"
  fi
  need_root "starting the Docker engine" "start dockerd yourself"
  say "engine: starting dockerd (log $DOCKERD_LOG)"
  if ! start_dockerd; then
    # overlay2 can fail where the root file system is itself an overlay: vfs always works.
    say "engine: dockerd did not come up (tail of its log below); again with --storage-driver=vfs"
    tail -n 5 "$DOCKERD_LOG" >&2 || true
    start_dockerd --storage-driver=vfs || fail "dockerd does not start: see $DOCKERD_LOG"
  fi
  say "engine: running ($(docker info --format '{{.ServerVersion}}, storage {{.Driver}}'))"
}

go_binary() {
  if command -v go > /dev/null; then
    command -v go
  elif [ -x /usr/local/go/bin/go ]; then
    echo /usr/local/go/bin/go
  else
    return 1
  fi
}

# compose_from_debian PLUGIN: Debian's docker-compose package (the file named by the suite's
# package index, its SHA-256 checked against the index), unpacked and installed as PLUGIN.
compose_from_debian() {
  local work status=0
  for tool in curl xz dpkg dpkg-deb sha256sum; do
    command -v "$tool" > /dev/null || { say "compose: no $tool for Debian's package"; return 1; }
  done
  work=$(mktemp -d)
  install_debian_compose "$1" "$work" || status=$?
  rm -rf "$work"
  return "$status"
}

install_debian_compose() {
  local plugin=$1 work=$2 arch entry filename sha256
  arch=$(dpkg --print-architecture)
  retry 3 curl -fsSL -o "$work/Packages.xz" \
    "$DEBIAN_MIRROR/dists/$COMPOSE_SUITE/main/binary-$arch/Packages.xz" || return 1
  entry=$(xz -dc "$work/Packages.xz" | awk '/^Package: docker-compose$/ {found = 1}
    found && /^(Filename|SHA256):/ {print $2} found && /^$/ {exit}')
  filename=$(echo "$entry" | sed -n 1p)
  sha256=$(echo "$entry" | sed -n 2p)
  [ -n "$filename" ] && [ -n "$sha256" ] || { say "compose: not in $COMPOSE_SUITE's index"; return 1; }
  say "compose: Debian's $(basename "$filename") ($COMPOSE_SUITE)"
  retry 3 curl -fsSL -o "$work/compose.deb" "$DEBIAN_MIRROR/$filename" || return 1
  echo "$sha256  $work/compose.deb" | sha256sum --check --quiet - || return 1
  dpkg-deb -x "$work/compose.deb" "$work/root" || return 1
  install -D -m 0755 "$work/root/usr/libexec/docker/cli-plugins/docker-compose" "$plugin"
  docker compose version > /dev/null 2>&1 || { rm -f "$plugin"; return 1; }
}

compose_from_source() {
  local plugin=$1 go
  go=$(go_binary) || fail "Compose v2 is missing and there is no Go toolchain to build it (install docker-compose-plugin, or Go >= 1.24)"
  say "compose: building $COMPOSE_MODULE/cmd@$COMPOSE_VERSION with $($go version)"
  local module="$CACHE/compose-build"
  mkdir -p "$module"
  (
    cd "$module"
    export GOPATH="$CACHE/go" GOCACHE="$CACHE/go-build" GOFLAGS=-mod=mod
    [ -f go.mod ] || "$go" mod init hsv-compose-build > /dev/null 2>&1
    # `go install` of the command is refused (the module has exclude directives): get it into
    # a scratch module, then build the package.
    retry 3 "$go" get "$COMPOSE_MODULE/cmd@$COMPOSE_VERSION"
    retry 2 "$go" build -trimpath -o docker-compose \
      -ldflags "-X $COMPOSE_MODULE/internal.Version=$COMPOSE_VERSION" "$COMPOSE_MODULE/cmd"
  )
  install -D -m 0755 "$module/docker-compose" "$plugin"
}

phase_compose() {
  if docker compose version > /dev/null 2>&1; then
    say "compose: $(docker compose version)"
    return
  fi
  local plugin=${DOCKER_CONFIG:-$HOME/.docker}/cli-plugins/docker-compose
  compose_from_debian "$plugin" || {
    say "compose: Debian's package did not install; building it from source"
    compose_from_source "$plugin"
  }
  say "compose: $(docker compose version) at $plugin"
}

phase_base() {
  if [ "$HSV_FLAVOUR" != pypi ] || [ "$HSV_BASE_IMAGE" != "$BASE_IMAGE_NAME" ]; then
    say "base: $HSV_FLAVOUR flavour on ${HSV_BASE_IMAGE}: not made here"
    return
  fi
  if docker image inspect "$BASE_IMAGE_NAME" > /dev/null 2>&1; then
    say "base: $BASE_IMAGE_NAME is there"
    return
  fi
  need_root "making the base image with debootstrap" "docker pull python:3.12-slim and set HSV_BASE_IMAGE=python:3.12-slim"
  if ! command -v debootstrap > /dev/null; then
    apt_update_once
    apt_install debootstrap
  fi
  local tree="$CACHE/rootfs-$BASE_SUITE"
  rm -rf "$tree"
  mkdir -p "$CACHE"
  say "base: debootstrap $BASE_SUITE ($BASE_PACKAGES) from $DEBIAN_MIRROR"
  retry 3 debootstrap --variant=minbase --include="$BASE_PACKAGES" "$BASE_SUITE" "$tree" \
    "$DEBIAN_MIRROR" > "$CACHE/debootstrap.log" 2>&1 \
    || fail "debootstrap failed: see $CACHE/debootstrap.log"
  # pip in the image must trust the certificate authorities this machine trusts (a proxy's
  # own, here and behind corporate proxies): the host's bundle replaces Debian's.
  if [ -f "$HOST_CA_BUNDLE" ]; then
    cp "$HOST_CA_BUNDLE" "$tree/etc/ssl/certs/ca-certificates.crt"
  fi
  rm -rf "$tree/var/cache/apt/archives"/*.deb "$tree/var/lib/apt/lists"/*
  tar -C "$tree" -c . | docker import \
    --change 'ENV PIP_CERT=/etc/ssl/certs/ca-certificates.crt' \
    --change 'ENV LANG=C.UTF-8' \
    --change 'CMD ["bash"]' \
    - "$BASE_IMAGE_NAME" > /dev/null
  rm -rf "$tree"
  say "base: $BASE_IMAGE_NAME ($(docker run --rm "$BASE_IMAGE_NAME" python3 --version))"
}

phase_image() {
  say "image: HSV_FLAVOUR=$HSV_FLAVOUR HSV_BASE_IMAGE=$HSV_BASE_IMAGE HSV_UID=$HSV_UID HSV_GID=$HSV_GID"
  retry 2 docker compose -f docker/compose.yaml build plant
  say "image: $(docker image inspect --format '{{.RepoTags}} {{.Size}} bytes' "hsv-sim:jazzy-$HSV_FLAVOUR")"
}

phases=("$@")
[ ${#phases[@]} -gt 0 ] || phases=(engine compose base image)
for phase in "${phases[@]}"; do
  case $phase in
    engine | compose | base | image) ;;
    *) fail "unknown phase $phase (engine, compose, base, image)" ;;
  esac
done

times=$(mktemp)
trap 'rm -f "$times"' EXIT
run_phase() {
  local phase=$1 phase_start=$SECONDS
  "phase_$phase"
  echo "$phase $((SECONDS - phase_start)) s" >> "$times"
}

# Getting Compose needs no engine (and building it from source is CPU-bound Go): it runs in the
# background, beside the engine's installation and the base image (network and disk), until
# the image phase needs it.
compose_pid=
compose_log=
if [[ " ${phases[*]} " == *" compose "* ]] && ! docker compose version > /dev/null 2>&1; then
  compose_log=$(mktemp)
  say "compose: missing; installed in the background (log $compose_log)"
  run_phase compose > "$compose_log" 2>&1 &
  compose_pid=$!
fi
wait_for_compose() {
  [ -n "$compose_pid" ] || return 0
  local status=0
  wait "$compose_pid" || status=$?
  cat "$compose_log" >&2
  rm -f "$compose_log"
  compose_pid=
  [ "$status" = 0 ] || fail "building Compose v2 failed (exit $status)"
}

for phase in "${phases[@]}"; do
  if [ "$phase" = compose ] && [ -n "$compose_pid" ]; then
    continue
  fi
  if [ "$phase" = image ]; then
    wait_for_compose
  fi
  run_phase "$phase"
done
wait_for_compose
say "phase times: $(paste -s -d, "$times" | sed 's/,/, /g') (total $SECONDS s)"

# tetherctl: the feeder control loop and operator console, packaged as a BlueOS extension.
#   docker build --build-arg VERSION=0.1.0 -t tetherctl .
#   docker run --rm --network host -v tetherctl-data:/data -e TETHER_PLANT=sim tetherctl  # simulated plant
#   docker run --rm --network host --device /dev/ttyUSB0 -v tetherctl-data:/data tetherctl  # the rig of /data/rig.toml
# On BlueOS: docs/operator-guide.md, section 5 (port 9130, the data directory, the MAVLink endpoint).
FROM python:3.11-slim

ARG VERSION=0.1.0
ARG OWNER=tetherctl
ARG REPO=tetherctl

# One port (9130: not used by BlueOS core; the 3D view comes through it under /viewer/).
# The hardware plant from the rig file in the data directory; until it exists the console
# says "no hardware configured" (TETHER_PLANT=sim: the simulated plant, explicitly).
# The plant's numba kernels are compiled into the image at build time (below), for a generic CPU
# of the image's architecture, so that the cache is valid on every machine the image runs on and
# the first start after an install or an update is a warm one (issue 18).
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    NUMBA_CACHE_DIR=/opt/tetherctl/numba-cache \
    NUMBA_CPU_NAME=generic \
    TETHER_HOST=0.0.0.0 \
    TETHER_PORT=9130 \
    TETHER_DATA_DIR=/data \
    TETHER_PLANT=hardware \
    TETHER_RIG_CONFIG=/data/rig.toml \
    TETHER_FEEDER_PORT=/dev/ttyUSB0 \
    TETHER_MAVLINK_URL=udpin:0.0.0.0:14660

WORKDIR /opt/tetherctl
# 1. the runtime dependencies alone, exactly as locked: docker/requirements.txt is the runtime
#    part of uv.lock with every hash (scripts/lock.sh writes it, CI checks it). This layer is
#    rebuilt only when the lock changes, not at every change of the code.
COPY docker/requirements.txt ./requirements.txt
RUN pip install --no-cache-dir --require-hashes --no-deps -r requirements.txt
# 2. the wheel (the dashboard static/ inside it as app.static), installed without its sources
COPY pyproject.toml setup.py README.md ./
COPY app ./app
COPY controller ./controller
COPY hardware ./hardware
COPY static ./static
COPY docker ./docker
RUN pip wheel --no-cache-dir --no-deps --wheel-dir /tmp/wheels . \
    && pip install --no-cache-dir --no-deps /tmp/wheels/tetherctl-*.whl \
    && rm -rf /tmp/wheels build ./*.egg-info app controller hardware static setup.py \
    && python -m app.runtime.warmup \
    && useradd --create-home --uid 1000 --groups dialout tether \
    && mkdir -p /data \
    && chown -R tether:tether /data "$NUMBA_CACHE_DIR"

USER tether
VOLUME ["/data"]
EXPOSE 9130

HEALTHCHECK --interval=15s --timeout=3s --start-period=20s --retries=3 \
    CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:%s/api/v1/health' % os.environ.get('TETHER_PORT', '9130'), timeout=2)" || exit 1

# One uvicorn worker: the process owns the feeder board and the MAVLink link. TETHER_PLANT picks
# the rig of TETHER_RIG_CONFIG (hardware, the default) or the simulated plant (sim).
CMD ["tetherctl", "serve"]

LABEL version="$VERSION"
LABEL type="device-integration"
LABEL tags='["tether", "winch", "rov", "control"]'
LABEL company='{"name": "tetherctl developers", "about": "Open tether management for small ROVs", "email": ""}'
LABEL authors='[{"name": "tetherctl developers", "email": ""}]'
LABEL readme="https://raw.githubusercontent.com/$OWNER/$REPO/{tag}/README.md"
LABEL links='{\
  "source": "https://github.com/'"$OWNER/$REPO"'",\
  "support": "https://github.com/'"$OWNER/$REPO"'/issues",\
  "documentation": "https://github.com/'"$OWNER/$REPO"'/blob/main/docs/operator-guide.md"\
}'
LABEL requirements="core >= 1.1"
LABEL permissions='{\
  "ExposedPorts": {"9130/tcp": {}},\
  "HostConfig": {\
    "Binds": ["/usr/blueos/extensions/tetherctl:/data"],\
    "Devices": [{"PathOnHost": "/dev/ttyUSB0", "PathInContainer": "/dev/ttyUSB0", "CgroupPermissions": "rwm"}],\
    "PortBindings": {"9130/tcp": [{"HostPort": ""}]},\
    "NetworkMode": "host",\
    "CapAdd": ["SYS_NICE"]\
  }\
}'

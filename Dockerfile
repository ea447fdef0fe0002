# tetherctl: the feeder control loop and operator console, packaged as a BlueOS extension.
#   docker build -t tetherctl .
#   docker run --rm -p 8000:8000 -p 8080:8080 -v tetherctl-data:/data tetherctl            # simulated plant
#   docker run --rm --network host --device /dev/ttyUSB0 -v tetherctl-data:/data \
#       -e TETHER_PLANT=hardware -e TETHER_FEEDER_PORT=/dev/ttyUSB0 \
#       -e TETHER_MAVLINK_URL=udpin:0.0.0.0:14660 tetherctl                                 # on a dive
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    NUMBA_CACHE_DIR=/tmp/numba-cache \
    TETHER_HOST=0.0.0.0 \
    TETHER_PORT=8000 \
    TETHER_VIEWER_PORT=8080 \
    TETHER_DATA_DIR=/data \
    TETHER_PLANT=sim \
    TETHER_FEEDER_PORT=/dev/ttyUSB0 \
    TETHER_MAVLINK_URL=udpin:0.0.0.0:14660 \
    TETHER_RIG_CONFIG=/opt/tetherctl/docker/rig.toml

WORKDIR /opt/tetherctl
# 1. the runtime dependencies alone (pyproject's [project] dependencies): this layer is rebuilt
#    only when pyproject.toml changes, not at every change of the code
COPY pyproject.toml ./
RUN python -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" > requirements.txt \
    && pip install --no-cache-dir -r requirements.txt
# 2. the wheel (the dashboard static/ inside it as app.static), installed without its sources
COPY setup.py README.md ./
COPY app ./app
COPY controller ./controller
COPY hardware ./hardware
COPY static ./static
COPY docker ./docker
RUN pip wheel --no-cache-dir --no-deps --wheel-dir /tmp/wheels . \
    && pip install --no-cache-dir --no-deps /tmp/wheels/tetherctl-*.whl \
    && rm -rf /tmp/wheels build ./*.egg-info app controller hardware static setup.py \
    && useradd --create-home --uid 1000 --groups dialout tether \
    && mkdir -p /data \
    && chown tether:tether /data

USER tether
VOLUME ["/data"]
EXPOSE 8000 8080

HEALTHCHECK --interval=15s --timeout=3s --start-period=20s --retries=3 \
    CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:%s/api/v1/health' % os.environ.get('TETHER_PORT', '8000'), timeout=2)" || exit 1

# One uvicorn worker: the process owns the feeder board and the MAVLink link. TETHER_PLANT picks
# the simulated plant (default) or the rig of TETHER_RIG_CONFIG (TETHER_PLANT=hardware).
CMD ["tetherctl", "serve"]

LABEL version="0.1.0"
LABEL type="device-integration"
LABEL tags='["tether", "winch", "rov", "control"]'
LABEL company='{"name": "tetherctl developers", "about": "Open tether management for small ROVs", "email": ""}'
LABEL authors='[{"name": "tetherctl developers", "email": ""}]'
LABEL requirements="core >= 1.1"
LABEL permissions='{\
  "ExposedPorts": {"8000/tcp": {}, "8080/tcp": {}},\
  "HostConfig": {\
    "Binds": ["/usr/blueos/extensions/tetherctl:/data"],\
    "Devices": [{"PathOnHost": "/dev/ttyUSB0", "PathInContainer": "/dev/ttyUSB0", "CgroupPermissions": "rwm"}],\
    "PortBindings": {"8000/tcp": [{"HostPort": ""}], "8080/tcp": [{"HostPort": ""}]},\
    "NetworkMode": "host"\
  }\
}'

# TraceKB service image: Debian's SWI-Prolog plus the project in a venv
# (gcc compiles kb/engine/_swipl.c, the C side of the Prolog bridge).
# Build from the repository root:  docker build -f docker/Dockerfile -t tracekb .
FROM python:3.11-slim-bookworm

RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends swi-prolog-nox gcc libc6-dev \
 && rm -rf /var/lib/apt/lists/*

RUN useradd --create-home --uid 10001 tracekb
WORKDIR /opt/tracekb
COPY pyproject.toml setup.py README.md ./
COPY kb ./kb
COPY service ./service
COPY client ./client
COPY ontology ./ontology
COPY rules ./rules
# The bundled ontology/ and rules/ are package data (tracekb.ontology, tracekb.rules).
RUN python -m venv /opt/tracekb/.venv \
 && /opt/tracekb/.venv/bin/pip install --no-cache-dir ./client .

USER tracekb
VOLUME ["/data"]
EXPOSE 8000
# Inside the container the service must listen on all interfaces; publish the
# port on the host's loopback only (compose.yaml does).
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s --retries=3 \
  CMD ["/opt/tracekb/.venv/bin/python", "-c", "import urllib.request,sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/health').status == 200 else 1)"]
ENTRYPOINT ["/opt/tracekb/.venv/bin/tracekb", "serve", "--data", "/data", "--host", "0.0.0.0", "--port", "8000"]

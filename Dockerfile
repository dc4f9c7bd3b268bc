# WMR Trajectory Lab in a container: the package with its media extra (matplotlib for the PNG/SVG
# charts, imageio-ffmpeg for MP4), run by the non-root user lab under tini.
#   docker build -t wmr-lab .
#   docker run --rm -p 8080:8080 wmr-lab                            # then open http://localhost:8080/
#   docker run --rm --read-only --tmpfs /tmp -p 8080:8080 wmr-lab   # read-only (also with --user)
# Read-only, /tmp must be a tmpfs: matplotlib's config directory (MPLCONFIGDIR), ffmpeg's MP4 and
# numba's cache live there. numba will not use the read-only cache compiled below, so
# wmr_core/_jit.py copies it into /tmp at start (milliseconds) instead of compiling again.
# tini is PID 1: it passes SIGTERM (docker stop) to the lab at once, also during start-up, and
# reaps the run worker; the kernel drops a signal PID 1 has no handler for.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    NUMBA_CACHE_DIR=/home/lab/.numba_cache \
    MPLCONFIGDIR=/tmp/matplotlib

RUN apt-get update && apt-get install -y --no-install-recommends tini && rm -rf /var/lib/apt/lists/* \
    && useradd --create-home --uid 10001 --shell /usr/sbin/nologin lab

WORKDIR /src
COPY pyproject.toml README.md ./
COPY wmr_core ./wmr_core
COPY app ./app
COPY static ./static
# As the Makefile installs (the build backend of pyproject.toml, then no build isolation), with
# the media extra that `make run` leaves out.
RUN pip install "setuptools>=68" "wheel" && pip install --no-build-isolation ".[media]" && cd / && rm -rf /src

USER lab
WORKDIR /home/lab
# Compile every numba kernel now, into a cache directory the lab user can write: the core's
# (warm_up) and the app's chart thinning, which an HTML export reaches as a browser's first view does.
RUN mkdir -p "$NUMBA_CACHE_DIR" && python -c "import wmr_core; wmr_core.warm_up()" \
    && wmr-lab simulate --out /tmp/warm-up.html 2>/dev/null && rm -rf /tmp/warm-up.html "$MPLCONFIGDIR"

EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD python -c "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8080/', timeout=4).status == 200 else 1)"
ENTRYPOINT ["/usr/bin/tini", "--"]
CMD ["wmr-lab", "--host", "0.0.0.0", "--port", "8080"]

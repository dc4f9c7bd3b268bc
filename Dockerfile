# WMR Trajectory Lab in a container:
#   docker build -t wmr-lab .
#   docker run --rm -p 8080:8080 wmr-lab      # then open http://localhost:8080/
# It also starts with --read-only (or another --user): numba's cache then falls back to a private
# directory in /tmp (give it one with --tmpfs /tmp), or to no cache (wmr_core/_jit.py).
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    NUMBA_CACHE_DIR=/home/lab/.numba_cache

RUN useradd --create-home --uid 10001 --shell /usr/sbin/nologin lab

WORKDIR /src
COPY pyproject.toml README.md ./
COPY wmr_core ./wmr_core
COPY app ./app
COPY static ./static
# The users' install (Makefile): the build backend of pyproject.toml, then no build isolation.
RUN pip install "setuptools>=68" "wheel" && pip install --no-build-isolation ".[media]" && cd / && rm -rf /src

USER lab
WORKDIR /home/lab
# Compile the numba kernel now, into a cache directory the lab user can write.
RUN mkdir -p "$NUMBA_CACHE_DIR" && python -c "import wmr_core; wmr_core.warm_up()"

EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD python -c "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8080/', timeout=4).status == 200 else 1)"
CMD ["wmr-lab", "--host", "0.0.0.0", "--port", "8080"]

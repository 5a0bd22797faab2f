# prreach-gcs: the ground risk service, the simulator and Dask workers share this one image.
#
# BASE_IMAGE is any image with python3 (>= 3.11) and its venv module: the official Python image
# by default; scripts/compose-smoke builds a Debian base with debootstrap where no image
# registry is reachable.  No secret is baked in: the database password and every other
# setting come from the environment at run time (see docs/deployment.md).
ARG BASE_IMAGE=python:3.12-slim-bookworm

FROM ${BASE_IMAGE} AS build
WORKDIR /src
COPY pyproject.toml README.md ./
COPY prreach_gcs prreach_gcs
COPY sim sim
RUN python3 -m venv /opt/prreach \
    && /opt/prreach/bin/pip install --no-cache-dir --disable-pip-version-check ".[postgres]"

FROM ${BASE_IMAGE}
COPY --from=build /opt/prreach /opt/prreach
COPY missions /opt/prreach/missions
RUN useradd --system --uid 10001 --user-group --create-home --home-dir /var/lib/prreach prreach
ENV PATH=/opt/prreach/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    MPLCONFIGDIR=/tmp/matplotlib
USER 10001:10001
WORKDIR /var/lib/prreach
EXPOSE 8000 14550/udp
CMD ["prreach-gcs", "serve", "--http", "0.0.0.0:8000"]

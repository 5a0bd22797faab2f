# PostgreSQL from Debian's packages for scripts/compose-smoke, where the official postgres
# image cannot be pulled; entrypoint.sh keeps the part of that image's contract that
# docker-compose.yml relies on (POSTGRES_USER / _PASSWORD / _DB, data in a volume).
ARG BASE_IMAGE
FROM ${BASE_IMAGE}
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends postgresql-15 \
    && rm -rf /var/lib/apt/lists/* \
    && install -d -o postgres -g postgres -m 700 /var/lib/postgresql/data \
    && install -d -o postgres -g postgres /run/postgresql
COPY entrypoint.sh /usr/local/bin/prreach-postgres-entrypoint
ENV PATH=/usr/lib/postgresql/15/bin:$PATH
USER postgres
ENTRYPOINT ["prreach-postgres-entrypoint"]
CMD ["postgres"]

# Tankside service image: `tankside serve` with the simulated tank, the panel and the 3-D view.
# Build and run with docker compose (docker-compose.yml); see docs/service.md.

# -- the panel's browser libraries (web/package.json) ---------------------------------------------------
FROM node:20-slim AS web
WORKDIR /web
COPY web/package.json web/package-lock.json ./
RUN npm ci --omit=dev --no-audit --no-fund

# -- the service ------------------------------------------------------------------------------------------
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    TANKSIDE_DATA=/data \
    TANKSIDE_HOST=0.0.0.0 \
    TANKSIDE_PORT=8000
# libglib2.0-0: needed by OpenCV's wheels (camera simulation and tracking)
RUN apt-get update \
    && apt-get install -y --no-install-recommends libglib2.0-0 \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
# installed as the wheel is: the panel and its browser libraries go into the package (setup.py)
COPY pyproject.toml setup.py MANIFEST.in README.md ./
COPY controller ./controller
COPY server ./server
COPY migrations ./migrations
COPY web ./web
COPY --from=web /web/node_modules ./web/node_modules
RUN pip install --no-cache-dir .
RUN useradd --create-home --uid 1000 tankside && mkdir -p /data && chown tankside /data
USER tankside
VOLUME ["/data"]
EXPOSE 8000 8081
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s \
    CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4)"
# Listening on 0.0.0.0 inside the container needs a token (TANKSIDE_TOKEN): the service refuses otherwise.
CMD ["tankside", "serve"]

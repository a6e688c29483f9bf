# Tankside as a service: `TANKSIDE_TOKEN=<at least 8 characters> docker compose up --build`
# The database (SQLite) and the track files live in the volume "tankside-data" (/data in the container).
# Ports are published on the host's loopback only; changing requests need "Authorization: Bearer <token>".
services:
  tankside:
    build: .
    image: tankside:latest
    restart: unless-stopped
    environment:
      TANKSIDE_TOKEN: ${TANKSIDE_TOKEN:?set TANKSIDE_TOKEN (at least 8 characters)}
      TANKSIDE_TANK: ${TANKSIDE_TANK:-sim}
      TANKSIDE_SIM_SPEED: ${TANKSIDE_SIM_SPEED:-1}
      # TANKSIDE_DB: postgresql+psycopg://tankside:secret@db/tankside   # any SQLAlchemy URL (driver not installed by default)
      # TANKSIDE_CONFIG: /data/tankside.toml                              # controller configuration (TOML)
    ports:
      - "127.0.0.1:8000:8000"   # REST API, live stream, panel
      - "127.0.0.1:8081:8081"   # 3-D view (viser)
    volumes:
      - tankside-data:/data
    stop_grace_period: 40s      # a running trial is stopped and stored as interrupted on shutdown

volumes:
  tankside-data:

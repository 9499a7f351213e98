# docker compose -f docker/compose.yaml up --build
# Set TRACEKB_ADMIN_TOKEN in the environment or read the generated token from
# the volume (/data/admin.token).
services:
  tracekb:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    environment:
      TRACEKB_ADMIN_TOKEN: ${TRACEKB_ADMIN_TOKEN:-}
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - tracekb-data:/data
    restart: unless-stopped

volumes:
  tracekb-data:

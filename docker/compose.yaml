# Two Loom replicas sharing one PostgreSQL (with a volume). No proxy: each replica
# has its own port. Jobs are claimed with FOR UPDATE SKIP LOCKED, so a job is run
# by exactly one replica. Start: docker compose -f docker/compose.yaml up --build
name: loom

x-loom: &loom
  build:
    context: ..
    dockerfile: docker/Dockerfile
  environment:
    LOOM_DATABASE_URL: postgresql://loom:loom@db:5432/loom
    LOOM_WORKERS: "2"
    LOOM_HOST: 0.0.0.0
    LOOM_PORT: "8000"
  depends_on:
    db:
      condition: service_healthy
  restart: unless-stopped
  healthcheck:
    test: ["CMD", "python", "-c", "import urllib.request,sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=2).status != 200)"]
    interval: 15s
    timeout: 3s
    start_period: 30s
    retries: 3

services:
  loom-1:
    <<: *loom
    ports: ["8001:8000"]
  loom-2:
    <<: *loom
    ports: ["8002:8000"]
  db:
    image: postgres:15
    environment:
      POSTGRES_USER: loom
      POSTGRES_PASSWORD: loom
      POSTGRES_DB: loom
    volumes:
      - loom-db:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U loom -d loom"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

volumes:
  loom-db:

# Loom service image: slim Python, non-root user, libusb for open3d, a health check.
# Build from the repository root: docker build -f docker/Dockerfile -t loom .
FROM python:3.11-slim

RUN apt-get update \
 && apt-get install -y --no-install-recommends libusb-1.0-0 libgomp1 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY pyproject.toml README.md ./
COPY schemas ./schemas
COPY graphs ./graphs
COPY perception ./perception
COPY service ./service
RUN pip install --no-cache-dir .

RUN useradd --create-home --uid 10001 loom && mkdir -p /data && chown loom /data
USER loom
ENV LOOM_HOST=0.0.0.0 \
    LOOM_PORT=8000 \
    LOOM_DATABASE_URL=sqlite:////data/loom.db
EXPOSE 8000
HEALTHCHECK --interval=15s --timeout=3s --start-period=20s --retries=3 \
  CMD python -c "import urllib.request,sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2).status != 200)"
CMD ["loom", "serve"]

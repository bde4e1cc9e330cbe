# One image for the API, the Ray head/workers and the MLflow server (docker-compose.yml).
FROM python:3.11-slim
RUN apt-get update && apt-get install -y --no-install-recommends git curl && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY cenav cenav
COPY server server
COPY workers workers
COPY web web
# torch==2.13.0 is pinned in pyproject.toml. Pass --build-arg TORCH_INDEX_URL=<a PyTorch wheel
# index> to take that index's build (CPU-only for small images, or a CUDA build for GPU
# workers); left empty, pip takes the registry's default build.
ARG TORCH_INDEX_URL=""
RUN if [ -n "$TORCH_INDEX_URL" ]; then pip install --no-cache-dir torch==2.13.0 --index-url "$TORCH_INDEX_URL"; fi
RUN pip install --no-cache-dir -e ".[dev]"
ENV CENAV_HOST=0.0.0.0 CENAV_DATA_DIR=/data PYTHONUNBUFFERED=1
EXPOSE 8765 8767
CMD ["python", "-m", "server.launch"]

# One image for the API, the Ray head/workers and the MLflow server (docker-compose.yml).
FROM python:3.11-slim
RUN apt-get update && apt-get install -y --no-install-recommends git curl && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY cenav cenav
COPY server server
COPY workers workers
COPY web web
RUN pip install --no-cache-dir -e ".[dev]"
ENV CENAV_HOST=0.0.0.0 CENAV_DATA_DIR=/data PYTHONUNBUFFERED=1
EXPOSE 8765 8767
CMD ["python", "-m", "server.launch"]

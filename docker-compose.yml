# CE-Nav beyond one machine: PostgreSQL, MLflow, a Ray head, N Ray workers and the API.
#   docker compose up -d --scale ray-worker=4      # more workers
# Job logs and outputs live in the `jobs` volume (shared by the API and the workers),
# MLflow artifacts in `mlflow-artifacts`, the databases in `pgdata`.
x-cenav-env: &cenav-env
  CENAV_DATABASE_URL: postgresql+psycopg://cenav:cenav@postgres:5432/cenav
  CENAV_MLFLOW_URI: http://mlflow:5000
  CENAV_DATA_DIR: /data
  CENAV_API_TOKEN: ${CENAV_API_TOKEN:-change-me}
  RAY_ADDRESS: ray-head:6379

services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: cenav
      POSTGRES_PASSWORD: cenav
      POSTGRES_DB: cenav
    volumes:
      - pgdata:/var/lib/postgresql/data
      - ./docker/init-mlflow-db.sql:/docker-entrypoint-initdb.d/init-mlflow-db.sql:ro
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U cenav -d cenav"]
      interval: 5s
      timeout: 5s
      retries: 20

  mlflow:
    image: cenav:latest
    build: .
    command: >
      mlflow server --backend-store-uri postgresql+psycopg://cenav:cenav@postgres:5432/mlflow
      --artifacts-destination /mlflow-artifacts --serve-artifacts --host 0.0.0.0 --port 5000
    volumes:
      - mlflow-artifacts:/mlflow-artifacts
    ports:
      - "127.0.0.1:8766:5000"
    depends_on:
      postgres:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:5000/health"]
      interval: 10s
      timeout: 5s
      retries: 20

  ray-head:
    image: cenav:latest
    command: ray start --head --port=6379 --num-cpus=0 --dashboard-host=0.0.0.0 --block
    environment: *cenav-env
    shm_size: 2gb
    volumes:
      - jobs:/data
    healthcheck:
      test: ["CMD", "ray", "status", "--address", "127.0.0.1:6379"]
      interval: 10s
      timeout: 10s
      retries: 20

  ray-worker:
    image: cenav:latest
    command: ray start --address=ray-head:6379 --block
    environment: *cenav-env
    shm_size: 2gb
    volumes:
      - jobs:/data
    depends_on:
      ray-head:
        condition: service_healthy
    deploy:
      replicas: 2

  api:
    image: cenav:latest
    command: python -m server.launch
    environment:
      <<: *cenav-env
      CENAV_HOST: 0.0.0.0
      CENAV_PORT: "8765"
      CENAV_VIEWER_PORT: "8767"
      CENAV_PUBLIC_HOST: 127.0.0.1
    ports:
      - "127.0.0.1:8765:8765"
      - "127.0.0.1:8767:8767"
    shm_size: 2gb
    volumes:
      - jobs:/data
    depends_on:
      postgres:
        condition: service_healthy
      mlflow:
        condition: service_healthy
      ray-head:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8765/api/health"]
      interval: 10s
      timeout: 5s
      retries: 20

volumes:
  pgdata:
  mlflow-artifacts:
  jobs:

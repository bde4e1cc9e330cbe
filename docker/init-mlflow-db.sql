-- A second database for the MLflow tracking store (the jobs live in `cenav`).
CREATE DATABASE mlflow OWNER cenav;

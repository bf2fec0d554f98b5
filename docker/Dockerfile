# One image for every node of humanoid-hil (plant, board hosts, PC controller, supervisor).
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PIP_NO_CACHE_DIR=1 \
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
RUN apt-get update && apt-get install -y --no-install-recommends libgl1 libglib2.0-0 \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/humanoid-hil
COPY pyproject.toml README.md ./
COPY bus bus
COPY plant plant
COPY boards boards
COPY pc_controller pc_controller
COPY hil hil
COPY configs configs
RUN pip install .
ENTRYPOINT ["hil"]

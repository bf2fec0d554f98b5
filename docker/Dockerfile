# One image for every node of humanoid-hil: the router (`hil router`), the plant, the board
# hosts, the PC controller and the supervisor (trace, Rerun telemetry).
#
# Built from a wheelhouse made on the host (`make docker-image`: docker/wheelhouse.sh), with no
# network inside the build: nothing is fetched from a registry but the base image, and the
# tests build that one themselves from Debian's packages (docker/build_base.sh):
#   docker build --build-arg BASE_IMAGE=hil-base:bookworm -f docker/Dockerfile -t humanoid-hil .
# The base needs python3 (3.11, the wheelhouse's) with venv, libgl1 and libglib2.0-0 (MuJoCo).
ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}
ENV PYTHONDONTWRITEBYTECODE=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 \
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \
    PATH=/opt/hil/bin:$PATH
# the dependencies and the native module: a layer that changes only with them
COPY out/docker/wheels/deps /wheels/deps
RUN python3 -m venv /opt/hil \
    && /opt/hil/bin/pip install --no-index --find-links /wheels/deps /wheels/deps/*.whl \
    && rm -rf /wheels/deps
COPY out/docker/wheels/project /wheels/project
RUN /opt/hil/bin/pip install --no-index --no-deps /wheels/project/*.whl && rm -rf /wheels
# the scenarios, laid out as in the repository: the installed packages find configs/ next to
# them, and the scenarios' relative files (../../plant/robots/coman/coman.xml) find the packages
WORKDIR /opt/humanoid-hil
COPY configs configs
RUN site="$(/opt/hil/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')" \
    && ln -s /opt/humanoid-hil/configs "$site/configs" && ln -s "$site/plant" plant \
    && hil --help >/dev/null
ENTRYPOINT ["hil"]

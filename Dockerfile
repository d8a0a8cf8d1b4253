# reach: headless training and evaluation image (CPU; MuJoCo renders through EGL or OSMesa).
FROM python:3.11-slim

RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      libegl1 libgl1 libgl1-mesa-dri libgles2 libosmesa6 libglvnd0 make \
 && rm -rf /var/lib/apt/lists/*

ENV MUJOCO_GL=egl \
    PYOPENGL_PLATFORM=egl \
    PIP_NO_CACHE_DIR=1

WORKDIR /opt/reach
COPY pyproject.toml README.md ./
COPY assets ./assets
COPY reach ./reach
# The CPU build of torch first, so the package's torch range never pulls a CUDA build.
RUN pip install --index-url https://download.pytorch.org/whl/cpu "torch==2.13.0" \
 && pip install .

WORKDIR /work
ENTRYPOINT ["reach"]
CMD ["--help"]

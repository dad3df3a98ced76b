# The image the manifests name (epivol:latest): Debian 12, the packages of
# scripts/install-deps.sh, and this repository built in RelWithDebInfo. GPU nodes need the
# NVIDIA container toolkit so EGL finds the driver; without one, Mesa llvmpipe renders.
FROM debian:12
COPY . /src/epivol
RUN bash /src/epivol/scripts/install-deps.sh \
 && cmake -S /src/epivol -B /src/epivol/build -DCMAKE_BUILD_TYPE=RelWithDebInfo -DEPIVOL_TESTS=OFF \
 && cmake --build /src/epivol/build -j"$(nproc)" \
 && install -m 755 /src/epivol/build/bin/epivol /src/epivol/build/bin/epivold \
      /src/epivol/build/bin/epivol-client /usr/local/bin/
WORKDIR /work

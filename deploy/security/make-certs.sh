#!/usr/bin/env bash
# make-certs.sh OUT_DIR [EXTRA_ROLE ...]
#
# A test CA for one fleet and one certificate per role, for Zenoh's mutual TLS and the
# role-based access control in router.json5: the role is the certificate's common name
# (CN=router, coordinator, plant, plant-controller, controller, monitor, operator, plus any
# EXTRA_ROLE, e.g. the per-node names `coordinator plan --acl-out` prints:
# plant.<host>.<fleet>, controller.<host>.<fleet>, coordinator.<fleet>).
#
# Every certificate carries subjectAltName DNS:localhost, IP:127.0.0.1 plus $PPC_CERT_SANS
# (comma-separated, e.g. "DNS:robot-host-1,IP:10.0.0.2") so the name check on connect passes
# for the hosts you deploy on. Keys are ECDSA P-256 (PKCS#8), valid $PPC_CERT_DAYS (365)
# days. OUT_DIR/ca.key signs the others: keep it off the robots.
set -euo pipefail
out=${1:?usage: make-certs.sh OUT_DIR [EXTRA_ROLE ...]}
shift
command -v openssl >/dev/null || { echo "make-certs.sh: openssl not found" >&2; exit 2; }
days=${PPC_CERT_DAYS:-365}
sans="DNS:localhost,IP:127.0.0.1${PPC_CERT_SANS:+,$PPC_CERT_SANS}"
mkdir -p "$out"
umask 077
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days "$days" \
  -subj "/CN=ppc-fleet-ca" -keyout "$out/ca.key" -out "$out/ca.pem" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
  2>/dev/null
for role in router coordinator plant plant-controller controller monitor operator "$@"; do
  ext=$(mktemp)
  printf '%s\n' "subjectAltName=$sans" "basicConstraints=CA:FALSE" \
    "keyUsage=critical,digitalSignature" "extendedKeyUsage=serverAuth,clientAuth" > "$ext"
  openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -subj "/CN=$role" \
    -keyout "$out/$role.key" -out "$out/$role.csr" 2>/dev/null
  openssl x509 -req -in "$out/$role.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" \
    -CAcreateserial -days "$days" -extfile "$ext" -out "$out/$role.pem" 2>/dev/null
  rm -f "$out/$role.csr" "$ext"
done
rm -f "$out/ca.srl"
chmod 644 "$out"/*.pem
echo "certificates for router coordinator plant plant-controller controller monitor operator $* in $out"

#!/bin/bash
# Makes a certificate authority and one certificate per host for mutual TLS between the
# bridges (docs/DEPLOY.md, "Securing the link"). Each certificate's common name is the
# host's name (what the Zenoh access control matches) and its subject alternative names
# are the addresses the other hosts connect to (what they verify).
#
#   tools/xhost/tls/make_certs.sh OUT_DIR NAME=SAN...     real certificates
#   tools/xhost/tls/make_certs.sh                         the committed TEST-ONLY set
#
# e.g. tools/xhost/tls/make_certs.sh /etc/tandem base=IP:192.168.1.10 right=IP:192.168.1.11
# writes OUT_DIR/ca.pem and ca-key.pem (reused when present: run again to add a host),
# and NAME.pem and NAME-key.pem for each host. Keep ca-key.pem off the hosts; give each
# host ca.pem and its own pair only.
#
# Without arguments it writes configs/deploy/tls: a test CA, `base` and `right`, an
# `intruder` (the same CA, a name no access control allows) and an `impostor-right`
# (named `right` but signed by another CA), for tests/integration/xhost_tls.rs. Their
# keys are public: never trust that CA anywhere.
set -euo pipefail
root=$(cd "$(dirname "$0")/../../.." && pwd)
days=36500 # the CAs (a trust anchor's own dates are not checked)

# ca DIR FILE SUBJECT: a self-signed CA (P-256), unless DIR/FILE.pem exists.
ca() {
    local dir=$1 file=$2 subject=$3
    [ -f "$dir/$file.pem" ] && [ -f "$dir/$file-key.pem" ] && return
    openssl req -x509 -new -nodes -newkey ec -pkeyopt ec_paramgen_curve:P-256 \
        -keyout "$dir/$file-key.pem" -out "$dir/$file.pem" -days "$days" -subj "$subject" \
        -addext "basicConstraints=critical,CA:TRUE" \
        -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
}

# leaf DIR CA NAME SAN ORG [FILE]: NAME's key and certificate, signed by DIR/CA.pem, for
# both ends of a link (a bridge listens and connects).
leaf() {
    local dir=$1 ca=$2 name=$3 san=$4 org=$5 file=${6:-$3}
    local ext
    ext=$(mktemp)
    cat >"$ext" <<EOF
basicConstraints=critical,CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=serverAuth,clientAuth
subjectAltName=$san
EOF
    openssl req -new -nodes -newkey ec -pkeyopt ec_paramgen_curve:P-256 \
        -keyout "$dir/$file-key.pem" -out "$dir/$file.csr" -subj "/O=$org/CN=$name" 2>/dev/null
    # `openssl ca` for its -startdate: valid since 2000, whatever a host's clock says.
    local db
    db=$(mktemp -d)
    touch "$db/index"
    openssl rand -hex 16 >"$db/serial"
    cat >"$db/ca.cnf" <<EOF
[ca]
default_ca = this
[this]
database = $db/index
new_certs_dir = $db
serial = $db/serial
default_md = sha256
policy = any
[any]
organizationName = optional
commonName = supplied
EOF
    openssl ca -batch -config "$db/ca.cnf" -cert "$dir/$ca.pem" -keyfile "$dir/$ca-key.pem" \
        -in "$dir/$file.csr" -out "$dir/$file.pem" -notext -startdate 20000101000000Z \
        -enddate 21250101000000Z -extfile "$ext" 2>/dev/null
    rm -rf "$dir/$file.csr" "$ext" "$db"
    echo "$dir/$file.pem: CN=$name, $san"
}

if [ $# -eq 0 ]; then
    out=$root/configs/deploy/tls
    org="tandem TEST ONLY"
    local_san="IP:127.0.0.1,DNS:localhost"
    mkdir -p "$out"
    rm -f "$out"/*.pem
    ca "$out" ca "/O=$org/CN=tandem test CA (TEST ONLY, key public)"
    ca "$out" other-ca "/O=$org/CN=another test CA (TEST ONLY, key public)"
    for name in base right intruder; do
        leaf "$out" ca "$name" "$local_san" "$org"
    done
    leaf "$out" other-ca right "$local_san" "$org" impostor-right
    # Nothing needs the CAs' keys again: the set is made whole or not at all.
    rm -f "$out/ca-key.pem" "$out/other-ca-key.pem"
    exit 0
fi

out=$1
shift
[ $# -gt 0 ] || { echo "usage: $0 OUT_DIR NAME=SAN..." >&2; exit 2; }
mkdir -p "$out"
ca "$out" ca "/O=tandem/CN=tandem CA"
for arg in "$@"; do
    name=${arg%%=*}
    san=${arg#*=}
    [ "$name" != "$arg" ] && [ -n "$san" ] || { echo "expected NAME=SAN, got $arg" >&2; exit 2; }
    leaf "$out" ca "$name" "$san" tandem
done
chmod 600 "$out"/*-key.pem

#!/usr/bin/env bash
# Regenerates the test PKI (never used outside tests): a CA, a server certificate for
# localhost / 127.0.0.1 and a client certificate, all valid for 100 years.
set -euo pipefail
cd "$(dirname "$0")"
days=36500
openssl req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.pem -days $days -subj "/CN=FisherPoser Test CA" 2>/dev/null
for who in server client; do
  openssl req -newkey rsa:2048 -nodes -keyout $who.key -out $who.csr -subj "/CN=fisherposer-test-$who" 2>/dev/null
  if [ $who = server ]; then ext="subjectAltName=DNS:localhost,IP:127.0.0.1"; else ext="extendedKeyUsage=clientAuth"; fi
  openssl x509 -req -in $who.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out $who.pem -days $days \
    -extfile <(echo "$ext") 2>/dev/null
  rm $who.csr
done
rm -f ca.srl
echo "test certificates written to $(pwd)"

// A Cyclone DDS participant (Debian's 0.10, with its DDS Security plugins) that reads the
// graph's /clock secured with an enclave of our keystore, for tests/security.rs.
//
// usage: clock_peer ENCLAVE_DIR PLUGIN_DIR DOMAIN SECONDS
// Prints "received N" (the samples read within SECONDS, stopping early at 20) and the
// last stamp, then exits 0 if N > 0.
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "Clock.h"
#include "dds/dds.h"

static void prop(dds_qos_t *qos, const char *name, const char *dir, const char *file) {
  char value[4096];
  snprintf(value, sizeof value, "%s%s/%s", file ? "file:" : "", dir, file ? file : "");
  if (!file) snprintf(value, sizeof value, "%s", dir);
  dds_qset_prop(qos, name, value);
}

int main(int argc, char **argv) {
  if (argc != 5) {
    fprintf(stderr, "usage: clock_peer ENCLAVE_DIR PLUGIN_DIR DOMAIN SECONDS\n");
    return 2;
  }
  const char *enclave = argv[1], *plugins = argv[2];
  char lib[4096];
  dds_qos_t *qos = dds_create_qos();
  snprintf(lib, sizeof lib, "%s/libdds_security_auth.so", plugins);
  dds_qset_prop(qos, "dds.sec.auth.library.path", lib);
  dds_qset_prop(qos, "dds.sec.auth.library.init", "init_authentication");
  dds_qset_prop(qos, "dds.sec.auth.library.finalize", "finalize_authentication");
  snprintf(lib, sizeof lib, "%s/libdds_security_crypto.so", plugins);
  dds_qset_prop(qos, "dds.sec.crypto.library.path", lib);
  dds_qset_prop(qos, "dds.sec.crypto.library.init", "init_crypto");
  dds_qset_prop(qos, "dds.sec.crypto.library.finalize", "finalize_crypto");
  snprintf(lib, sizeof lib, "%s/libdds_security_ac.so", plugins);
  dds_qset_prop(qos, "dds.sec.access.library.path", lib);
  dds_qset_prop(qos, "dds.sec.access.library.init", "init_access_control");
  dds_qset_prop(qos, "dds.sec.access.library.finalize", "finalize_access_control");
  prop(qos, "dds.sec.auth.identity_ca", enclave, "identity_ca.cert.pem");
  prop(qos, "dds.sec.auth.identity_certificate", enclave, "cert.pem");
  prop(qos, "dds.sec.auth.private_key", enclave, "key.pem");
  prop(qos, "dds.sec.access.permissions_ca", enclave, "permissions_ca.cert.pem");
  prop(qos, "dds.sec.access.governance", enclave, "governance.p7s");
  prop(qos, "dds.sec.access.permissions", enclave, "permissions.p7s");
  dds_entity_t participant = dds_create_participant((dds_domainid_t)atoi(argv[3]), qos, NULL);
  dds_delete_qos(qos);
  if (participant < 0) {
    fprintf(stderr, "cannot create the secured participant: %s\n", dds_strretcode(-participant));
    return 1;
  }
  dds_entity_t topic = dds_create_topic(participant, &rosgraph_msgs_msg_dds__Clock__desc, "rt/clock", NULL, NULL);
  if (topic < 0) {
    fprintf(stderr, "cannot create rt/clock: %s\n", dds_strretcode(-topic));
    return 1;
  }
  dds_qos_t *rq = dds_create_qos();
  dds_qset_reliability(rq, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_entity_t reader = dds_create_reader(participant, topic, rq, NULL);
  dds_delete_qos(rq);
  if (reader < 0) {
    fprintf(stderr, "cannot read rt/clock: %s\n", dds_strretcode(-reader));
    return 1;
  }
  printf("ready\n");
  fflush(stdout);
  int received = 0;
  rosgraph_msgs_msg_dds__Clock_ last = {0};
  dds_time_t end = dds_time() + DDS_SECS(atoi(argv[4]));
  while (dds_time() < end && received < 20) {
    void *samples[1] = {NULL};
    dds_sample_info_t info[1];
    rosgraph_msgs_msg_dds__Clock_ msg;
    samples[0] = &msg;
    int n = dds_take(reader, samples, info, 1, 1);
    if (n > 0 && info[0].valid_data) {
      received++;
      last = msg;
    } else {
      dds_sleepfor(DDS_MSECS(10));
    }
  }
  printf("received %d, last stamp %d.%09u\n", received, last.clock.sec, last.clock.nanosec);
  dds_delete(participant);
  return received > 0 ? 0 : 1;
}

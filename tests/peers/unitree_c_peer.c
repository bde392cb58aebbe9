/* A G1 client in C on CycloneDDS 0.10 (Debian's cyclonedds-dev), with types from idlc on Unitree's
 * unitree_hg / unitree_api IDL and Unitree's CRC over the message struct, as unitree_sdk2's C++
 * examples compute it. Against `g1-stack sim-server` it reads rt/lowstate (every CRC checked), calls
 * the loco RPC GetFsmId, moves an arm through rt/arm_sdk (weight ramped in and out), then holds the
 * robot through rt/lowcmd; it prints one JSON line of what it measured.
 * usage: unitree_c_peer DOMAIN IFACE SECONDS */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "dds/dds.h"
#include "unitree_hg.h"

_Static_assert(sizeof(unitree_hg_msg_dds__LowCmd_) == 1004, "LowCmd_ layout is Unitree's 1004 bytes");
_Static_assert(sizeof(unitree_hg_msg_dds__LowState_) == 2092, "LowState_ layout is Unitree's 2092 bytes");

#define LEFT_SHOULDER_ROLL 16
#define MODE_MACHINE 5

/* Unitree's crc32_core (unitree_sdk2 examples): MSB first, poly 0x04C11DB7, over all words but the CRC */
static uint32_t crc32_core(const uint32_t *ptr, uint32_t len) {
  uint32_t xbit, data, crc = 0xFFFFFFFF;
  const uint32_t poly = 0x04c11db7;
  for (uint32_t i = 0; i < len; i++) {
    xbit = 1u << 31;
    data = ptr[i];
    for (uint32_t bits = 0; bits < 32; bits++) {
      if (crc & 0x80000000) { crc <<= 1; crc ^= poly; } else crc <<= 1;
      if (data & xbit) crc ^= poly;
      xbit >>= 1;
    }
  }
  return crc;
}
#define MSG_CRC(m) crc32_core((const uint32_t *)(m), (sizeof(*(m)) >> 2) - 1)

static double now_s(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

static dds_entity_t pp;
static dds_entity_t st_reader;
static long n_states, bad_crc, non_increasing;
static uint32_t last_tick, first_tick;
static unitree_hg_msg_dds__LowState_ latest;

/* take every LowState that arrived; 1 if any */
static int pump(void) {
  static unitree_hg_msg_dds__LowState_ buf[64];
  void *ptrs[64];
  dds_sample_info_t info[64];
  for (int i = 0; i < 64; i++) ptrs[i] = &buf[i];
  int got = 0, n;
  while ((n = dds_take(st_reader, ptrs, info, 64, 64)) > 0) {
    for (int i = 0; i < n; i++) {
      if (!info[i].valid_data) continue;
      if (MSG_CRC(&buf[i]) != buf[i].crc) { bad_crc++; continue; }
      if (n_states == 0) first_tick = buf[i].tick;
      else if (buf[i].tick <= last_tick) non_increasing++;
      last_tick = buf[i].tick;
      latest = buf[i];
      n_states++;
      got = 1;
    }
  }
  return got;
}

static void sleep_s(double s) {
  struct timespec t = {(time_t)s, (long)((s - (time_t)s) * 1e9)};
  nanosleep(&t, NULL);
}

static void hold(unitree_hg_msg_dds__LowCmd_ *c, const float *q, int lo, int hi, float kp, float kd) {
  memset(c, 0, sizeof(*c));
  c->mode_machine = MODE_MACHINE;
  for (int i = lo; i < hi; i++) {
    c->motor_cmd[i].mode = 1;
    c->motor_cmd[i].q = q[i];
    c->motor_cmd[i].kp = kp;
    c->motor_cmd[i].kd = kd;
  }
}

int main(int argc, char **argv) {
  if (argc != 4) { fprintf(stderr, "usage: %s DOMAIN IFACE SECONDS\n", argv[0]); return 2; }
  int domain = atoi(argv[1]);
  double seconds = atof(argv[3]);
  char xml[512]; /* the configuration Unitree's ChannelFactory builds: pinned to one interface */
  snprintf(xml, sizeof xml, "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"%s\" "
           "priority=\"default\" multicast=\"default\"/></Interfaces></General></Domain></CycloneDDS>", argv[2]);
  if (dds_create_domain(domain, xml) < 0) { fprintf(stderr, "dds_create_domain failed\n"); return 1; }
  pp = dds_create_participant(domain, NULL, NULL);
  if (pp < 0) { fprintf(stderr, "dds_create_participant: %s\n", dds_strretcode(-pp)); return 1; }
  dds_qos_t *deep = dds_create_qos();
  dds_qset_history(deep, DDS_HISTORY_KEEP_LAST, 1024);
  dds_entity_t t_state = dds_create_topic(pp, &unitree_hg_msg_dds__LowState__desc, "rt/lowstate", NULL, NULL);
  dds_entity_t t_cmd = dds_create_topic(pp, &unitree_hg_msg_dds__LowCmd__desc, "rt/lowcmd", NULL, NULL);
  dds_entity_t t_arm = dds_create_topic(pp, &unitree_hg_msg_dds__LowCmd__desc, "rt/arm_sdk", NULL, NULL);
  dds_entity_t t_req = dds_create_topic(pp, &unitree_api_msg_dds__Request__desc, "rt/api/sport/request", NULL, NULL);
  dds_entity_t t_resp = dds_create_topic(pp, &unitree_api_msg_dds__Response__desc, "rt/api/sport/response", NULL, NULL);
  st_reader = dds_create_reader(pp, t_state, deep, NULL);
  dds_entity_t resp_reader = dds_create_reader(pp, t_resp, deep, NULL);
  dds_entity_t req_writer = dds_create_writer(pp, t_req, NULL, NULL);
  dds_entity_t arm_writer = dds_create_writer(pp, t_arm, NULL, NULL);
  dds_entity_t cmd_writer = dds_create_writer(pp, t_cmd, NULL, NULL);
  if (st_reader < 0 || resp_reader < 0 || req_writer < 0 || arm_writer < 0 || cmd_writer < 0) {
    fprintf(stderr, "creating endpoints failed\n");
    return 1;
  }

  double t0 = now_s();
  while (n_states == 0 && now_s() - t0 < 10.0) { pump(); sleep_s(0.005); }
  printf("{\"first_state_s\": %.3f", now_s() - t0);
  if (n_states == 0) { printf("}\n"); return 0; }

  /* rt/lowstate: every sample over SECONDS, each CRC checked */
  long n0 = n_states, bad0 = bad_crc;
  uint32_t tick0 = last_tick;
  t0 = now_s();
  while (now_s() - t0 < seconds) { pump(); sleep_s(0.001); }
  double wall = now_s() - t0;
  printf(", \"lowstate\": {\"samples\": %ld, \"wall_s\": %.3f, \"rate_hz\": %.1f, \"tick_span_s\": %.3f, "
         "\"bad_crc\": %ld, \"non_increasing\": %ld, \"mode_machine\": %d}",
         n_states - n0, wall, (n_states - n0) / wall, (last_tick - tick0) / 1000.0, bad_crc - bad0, non_increasing,
         latest.mode_machine);

  /* loco RPC GetFsmId (api 7001) as Unitree's RPC client sends it */
  dds_publication_matched_status_t pm;
  t0 = now_s();
  do { dds_get_publication_matched_status(req_writer, &pm); sleep_s(0.01); } while (pm.current_count == 0 && now_s() - t0 < 3.0);
  unitree_api_msg_dds__Request_ req;
  memset(&req, 0, sizeof req);
  req.header.identity.id = (int64_t)(now_s() * 1e9);
  req.header.identity.api_id = 7001;
  req.parameter = "{}";
  dds_write(req_writer, &req);
  int code = -1;
  char data[256] = "";
  void *rp[8] = {NULL};
  dds_sample_info_t ri[8];
  t0 = now_s();
  while (code < 0 && now_s() - t0 < 3.0) {
    int n = dds_take(resp_reader, rp, ri, 8, 8);
    for (int i = 0; i < n; i++) {
      unitree_api_msg_dds__Response_ *r = rp[i];
      if (ri[i].valid_data && r->header.identity.id == req.header.identity.id) {
        code = r->header.status.code;
        snprintf(data, sizeof data, "%s", r->data);
      }
    }
    if (n > 0) dds_return_loan(resp_reader, rp, n);
    sleep_s(0.005);
  }
  printf(", \"get_fsm_id\": {\"code\": %d, \"data\": \"", code);
  for (char *p = data; *p; p++) if (*p != '"' && *p != '\\') putchar(*p);
  printf("\"}");

  /* rt/arm_sdk: the left shoulder 0.3 rad out, weight 0 -> 1 over 1 s, hold 1 s, back and weight -> 0 */
  pump();
  float q0[35], target[35];
  for (int i = 0; i < 35; i++) q0[i] = target[i] = latest.motor_state[i].q;
  target[LEFT_SHOULDER_ROLL] += 0.3f;
  unitree_hg_msg_dds__LowCmd_ cmd;
  long sent = 0;
  double err = -1.0;
  t0 = now_s();
  for (double t; (t = now_s() - t0) < 3.0;) {
    float w = t < 2.0 ? (t < 1.0 ? (float)t : 1.0f) : (float)(3.0 - t);
    hold(&cmd, t < 2.0 ? target : q0, 15, 29, 60.0f, 1.5f);
    cmd.motor_cmd[29].q = w;
    cmd.crc = MSG_CRC(&cmd);
    dds_write(arm_writer, &cmd);
    sent++;
    pump();
    if (t < 2.0) err = latest.motor_state[LEFT_SHOULDER_ROLL].q - target[LEFT_SHOULDER_ROLL];
    sleep_s(0.002);
  }
  printf(", \"arm_sdk\": {\"sent\": %ld, \"shoulder_err_rad\": %.4f}", sent, err < 0 ? -err : err);

  /* rt/lowcmd: hold the measured posture for 1 s at 500 Hz */
  pump();
  for (int i = 0; i < 35; i++) q0[i] = latest.motor_state[i].q;
  sent = 0;
  t0 = now_s();
  while (now_s() - t0 < 1.0) {
    hold(&cmd, q0, 0, 29, 80.0f, 2.0f);
    cmd.crc = MSG_CRC(&cmd);
    dds_write(cmd_writer, &cmd);
    sent++;
    pump();
    sleep_s(0.002);
  }
  printf(", \"lowcmd\": {\"sent\": %ld}, \"bad_crc_total\": %ld}\n", sent, bad_crc);
  fflush(stdout);
  dds_delete(pp);
  return 0;
}

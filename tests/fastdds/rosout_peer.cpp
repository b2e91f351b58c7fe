// A Fast DDS participant (Debian's 2.9, built with DDS Security) that reads a node's
// /rosout secured with an enclave of our keystore, for tests/security.rs.
//
// usage: rosout_peer ENCLAVE_DIR DOMAIN SECONDS
// Prints "ready" once its reader exists, then each line it reads as "<name>: <msg>",
// stopping after 3 lines or SECONDS, then "received N"; exits 0 if N > 0.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>

using namespace eprosima::fastdds::dds;
using eprosima::fastcdr::Cdr;
using eprosima::fastcdr::FastBuffer;
using eprosima::fastrtps::rtps::InstanceHandle_t;
using eprosima::fastrtps::rtps::SerializedPayload_t;

// rcl_interfaces/msg/Log: builtin_interfaces/Time stamp, uint8 level, string name, msg,
// file, function, uint32 line.
struct LogLine {
  int32_t sec = 0;
  uint32_t nanosec = 0;
  uint8_t level = 0;
  std::string name, msg, file, function;
  uint32_t line = 0;
};

class LogType : public TopicDataType {
 public:
  LogType() {
    setName("rcl_interfaces::msg::dds_::Log_");
    m_typeSize = 65536;
    m_isGetKeyDefined = false;
  }
  bool serialize(void* data, SerializedPayload_t* payload) override {
    auto* m = static_cast<LogLine*>(data);
    FastBuffer buffer(reinterpret_cast<char*>(payload->data), payload->max_size);
    Cdr out(buffer, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
    payload->encapsulation = out.endianness() == Cdr::BIG_ENDIANNESS ? CDR_BE : CDR_LE;
    out.serialize_encapsulation();
    out << m->sec << m->nanosec << m->level << m->name << m->msg << m->file << m->function
        << m->line;
    payload->length = static_cast<uint32_t>(out.getSerializedDataLength());
    return true;
  }
  bool deserialize(SerializedPayload_t* payload, void* data) override {
    auto* m = static_cast<LogLine*>(data);
    FastBuffer buffer(reinterpret_cast<char*>(payload->data), payload->length);
    Cdr in(buffer, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
    in.read_encapsulation();
    in >> m->sec >> m->nanosec >> m->level >> m->name >> m->msg >> m->file >> m->function >>
        m->line;
    return true;
  }
  std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
    auto* m = static_cast<LogLine*>(data);
    return [m] {
      return static_cast<uint32_t>(4 + 4 + 4 + 4 + 4 * 4 + m->name.size() + m->msg.size() +
                                   m->file.size() + m->function.size() + 4 + 4 + 16);
    };
  }
  void* createData() override { return new LogLine(); }
  void deleteData(void* data) override { delete static_cast<LogLine*>(data); }
  bool getKey(void*, InstanceHandle_t*, bool) override { return false; }
};

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: rosout_peer ENCLAVE_DIR DOMAIN SECONDS\n");
    return 2;
  }
  std::string dir = argv[1];
  auto file = [&](const char* name) { return "file://" + dir + "/" + name; };
  DomainParticipantQos qos;
  auto& props = qos.properties().properties();
  props.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
  props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", file("identity_ca.cert.pem"));
  props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", file("cert.pem"));
  props.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", file("key.pem"));
  props.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
  props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca",
                     file("permissions_ca.cert.pem"));
  props.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", file("governance.p7s"));
  props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", file("permissions.p7s"));
  props.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
  // UDP only: shared memory serves only other Fast DDS processes.
  qos.transport().use_builtin_transports = false;
  qos.transport().user_transports.push_back(
      std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>());
  auto* factory = DomainParticipantFactory::get_instance();
  DomainParticipant* participant = factory->create_participant(std::atoi(argv[2]), qos);
  if (participant == nullptr) {
    std::fprintf(stderr, "cannot create the secured participant\n");
    return 1;
  }
  TypeSupport type(new LogType());
  type.register_type(participant);
  Topic* topic = participant->create_topic("rt/rosout", type.get_type_name(), TOPIC_QOS_DEFAULT);
  Subscriber* subscriber = participant->create_subscriber(SUBSCRIBER_QOS_DEFAULT);
  // rcl's /rosout QoS: reliable, transient local, so lines from before we joined come too.
  DataReaderQos rq = DATAREADER_QOS_DEFAULT;
  rq.reliability().kind = RELIABLE_RELIABILITY_QOS;
  rq.durability().kind = TRANSIENT_LOCAL_DURABILITY_QOS;
  DataReader* reader = topic && subscriber ? subscriber->create_datareader(topic, rq) : nullptr;
  if (reader == nullptr) {
    std::fprintf(stderr, "cannot read rt/rosout (not allowed by the permissions?)\n");
    return 1;
  }
  std::printf("ready\n");
  std::fflush(stdout);
  int received = 0;
  auto end = std::chrono::steady_clock::now() + std::chrono::seconds(std::atoi(argv[3]));
  while (std::chrono::steady_clock::now() < end && received < 3) {
    LogLine msg;
    SampleInfo info;
    if (reader->take_next_sample(&msg, &info) == ReturnCode_t::RETCODE_OK && info.valid_data) {
      received++;
      std::printf("%s: %s\n", msg.name.c_str(), msg.msg.c_str());
      std::fflush(stdout);
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  std::printf("received %d\n", received);
  std::fflush(stdout);
  participant->delete_contained_entities();
  factory->delete_participant(participant);
  return received > 0 ? 0 : 1;
}

// fastdds-probe: the supervisor's ROS 2 topics seen through eProsima Fast DDS (ROS 2's default
// middleware), an implementation independent of the Cyclone DDS the daemon publishes with.
//
// The types are written here by hand from the ROS 2 message definitions (std_msgs/String,
// std_msgs/Bool, diagnostic_msgs/DiagnosticArray as rosidl generates them: plain CDR, final
// structs), so a mismatch in names or layout on the daemon's side shows up as nothing received
// or a deserialisation error here.
//
//   fastdds-probe --domain 42 --namespace /robot1 [--listen gesture_commands,state,persons,diagnostics]
//                 [--until TOPIC] [--seconds S] [--interface-address 127.0.0.1]
//
// Prints one JSON object per line on stdout: {"event":"ready"}, {"event":"matched",...},
// {"topic":"gesture_commands","data":"navigate N","t":...}. Reads commands on stdin: "estop"
// publishes std_msgs/Bool true on <namespace>/estop (then {"event":"sent",...}), "quit" ends.
// "t" is CLOCK_MONOTONIC seconds, the clock the daemon's loop runs on.
//
// Only UDPv4 on the given address (loopback by default), unicast discovery to that address, no
// multicast, no shared memory: nothing leaves the machine.
#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <iostream>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

using namespace eprosima::fastdds::dds;
using eprosima::fastcdr::Cdr;
using eprosima::fastcdr::FastBuffer;
using eprosima::fastrtps::rtps::InstanceHandle_t;
using eprosima::fastrtps::rtps::IPLocator;
using eprosima::fastrtps::rtps::Locator_t;
using eprosima::fastrtps::rtps::SerializedPayload_t;

namespace {

std::mutex out_mutex;

double monotonic_s() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

std::string json_string(const std::string& s) {
    std::string out = "\"";
    for (unsigned char c : s) {
        switch (c) {
            case '"': out += "\\\""; break;
            case '\\': out += "\\\\"; break;
            case '\n': out += "\\n"; break;
            case '\r': out += "\\r"; break;
            case '\t': out += "\\t"; break;
            default:
                if (c < 0x20) {
                    char buf[8];
                    std::snprintf(buf, sizeof buf, "\\u%04x", c);
                    out += buf;
                } else {
                    out += static_cast<char>(c);
                }
        }
    }
    return out + "\"";
}

void emit(const std::string& json_object) {
    std::lock_guard<std::mutex> lock(out_mutex);
    std::cout << json_object << std::endl;  // endl flushes: the test reads line by line
}

// ---- the ROS 2 message types, as rosidl_typesupport_fastrtps lays them out ------------------

struct KeyValue {
    std::string key, value;
};
struct DiagnosticStatus {
    uint8_t level = 0;
    std::string name, message, hardware_id;
    std::vector<KeyValue> values;
};
struct DiagnosticArray {
    int32_t sec = 0;
    uint32_t nanosec = 0;
    std::string frame_id;
    std::vector<DiagnosticStatus> status;
};

void write_fields(Cdr& cdr, const std::string& s) { cdr << s; }
void write_fields(Cdr& cdr, const bool& b) { cdr << b; }
void read_fields(Cdr& cdr, std::string& s) { cdr >> s; }
void read_fields(Cdr& cdr, bool& b) { cdr >> b; }
void write_fields(Cdr&, const DiagnosticArray&) {}  // never published by the probe
void read_fields(Cdr& cdr, DiagnosticArray& a) {
    cdr >> a.sec >> a.nanosec >> a.frame_id;
    uint32_t n = 0;
    cdr >> n;
    a.status.resize(n);
    for (auto& st : a.status) {
        cdr >> st.level >> st.name >> st.message >> st.hardware_id;
        uint32_t m = 0;
        cdr >> m;
        st.values.resize(m);
        for (auto& kv : st.values) cdr >> kv.key >> kv.value;
    }
}

// One TopicDataType for every message: what fastddsgen would generate, minus the key handling
// these keyless types do not need.
template <typename T>
class RosType : public TopicDataType {
public:
    explicit RosType(const char* dds_type_name) {
        setName(dds_type_name);
        m_typeSize = 64 * 1024;  // upper bound for one serialised sample (state JSON is < 2 KiB)
        m_isGetKeyDefined = false;
    }
    bool serialize(void* data, SerializedPayload_t* payload) override {
        FastBuffer buffer(reinterpret_cast<char*>(payload->data), payload->max_size);
        Cdr cdr(buffer, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
        payload->encapsulation = cdr.endianness() == Cdr::BIG_ENDIANNESS ? CDR_BE : CDR_LE;
        try {
            cdr.serialize_encapsulation();
            write_fields(cdr, *static_cast<T*>(data));
        } catch (const std::exception&) {
            return false;
        }
        payload->length = static_cast<uint32_t>(cdr.getSerializedDataLength());
        return true;
    }
    bool deserialize(SerializedPayload_t* payload, void* data) override {
        FastBuffer buffer(reinterpret_cast<char*>(payload->data), payload->length);
        Cdr cdr(buffer, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
        try {
            cdr.read_encapsulation();
            payload->encapsulation = cdr.endianness() == Cdr::BIG_ENDIANNESS ? CDR_BE : CDR_LE;
            read_fields(cdr, *static_cast<T*>(data));
        } catch (const std::exception& e) {
            emit(std::string("{\"event\":\"deserialize_error\",\"type\":") + json_string(getName()) +
                 ",\"error\":" + json_string(e.what()) + "}");
            return false;
        }
        return true;
    }
    std::function<uint32_t()> getSerializedSizeProvider(void*) override {
        return [this]() { return m_typeSize; };
    }
    void* createData() override { return new T(); }
    void deleteData(void* data) override { delete static_cast<T*>(data); }
    bool getKey(void*, InstanceHandle_t*, bool) override { return false; }
};

std::string to_json(const std::string& s) { return json_string(s); }
std::string to_json(const DiagnosticArray& a) {
    std::ostringstream o;
    o << "{\"stamp\":[" << a.sec << "," << a.nanosec << "],\"frame_id\":" << json_string(a.frame_id)
      << ",\"status\":[";
    for (size_t i = 0; i < a.status.size(); ++i) {
        const auto& st = a.status[i];
        o << (i ? "," : "") << "{\"level\":" << static_cast<int>(st.level) << ",\"name\":" << json_string(st.name)
          << ",\"message\":" << json_string(st.message) << ",\"hardware_id\":" << json_string(st.hardware_id)
          << ",\"values\":{";
        for (size_t j = 0; j < st.values.size(); ++j) {
            o << (j ? "," : "") << json_string(st.values[j].key) << ":" << json_string(st.values[j].value);
        }
        o << "}}";
    }
    o << "]}";
    return o.str();
}

std::atomic<bool> until_seen{false};

template <typename T>
class PrintingListener : public DataReaderListener {
public:
    PrintingListener(std::string topic, bool is_until) : topic_(std::move(topic)), is_until_(is_until) {}
    void on_data_available(DataReader* reader) override {
        T sample;
        SampleInfo info;
        while (reader->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
            if (!info.valid_data) continue;
            emit("{\"topic\":" + json_string(topic_) + ",\"data\":" + to_json(sample) +
                 ",\"t\":" + std::to_string(monotonic_s()) + "}");
            if (is_until_) until_seen = true;
        }
    }
    void on_subscription_matched(DataReader*, const SubscriptionMatchedStatus& status) override {
        emit("{\"event\":\"matched\",\"topic\":" + json_string(topic_) +
             ",\"writers\":" + std::to_string(status.current_count) + "}");
    }

private:
    std::string topic_;
    bool is_until_;
};

class MatchListener : public DataWriterListener {
public:
    explicit MatchListener(std::string topic) : topic_(std::move(topic)) {}
    void on_publication_matched(DataWriter*, const PublicationMatchedStatus& status) override {
        emit("{\"event\":\"matched\",\"topic\":" + json_string(topic_) +
             ",\"readers\":" + std::to_string(status.current_count) + "}");
    }

private:
    std::string topic_;
};

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, sep)) {
        if (!item.empty()) out.push_back(item);
    }
    return out;
}

std::string dds_topic(const std::string& ns, const std::string& name) {
    // ROS 2's mapping: "rt" + fully qualified name; the root namespace "/" adds nothing
    return "rt" + (ns == "/" ? std::string() : ns) + "/" + name;
}

int usage() {
    std::cerr << "usage: fastdds-probe --domain N --namespace /NS [--listen a,b] [--until TOPIC] "
                 "[--seconds S] [--interface-address A]\n";
    return 2;
}

}  // namespace

int main(int argc, char** argv) {
    int domain = -1;
    std::string ns = "/";
    std::string listen = "gesture_commands,state,persons,diagnostics";
    std::string until;
    std::string address = "127.0.0.1";
    double seconds = 60.0;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        if (i + 1 >= argc) return usage();
        std::string v = argv[++i];
        if (a == "--domain") domain = std::stoi(v);
        else if (a == "--namespace") ns = v;
        else if (a == "--listen") listen = v;
        else if (a == "--until") until = v;
        else if (a == "--seconds") seconds = std::stod(v);
        else if (a == "--interface-address") address = v;
        else return usage();
    }
    if (domain < 0) return usage();

    DomainParticipantQos pqos;
    pqos.name("fastdds-probe");
    auto& transport = pqos.transport();
    transport.use_builtin_transports = false;  // no shared memory, no default interfaces
    auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
    udp->interfaceWhiteList.push_back(address);
    transport.user_transports.push_back(udp);
    auto& builtin = pqos.wire_protocol().builtin;
    Locator_t peer;
    peer.kind = LOCATOR_KIND_UDPv4;
    IPLocator::setIPv4(peer, address);
    builtin.initialPeersList.push_back(peer);  // port 0: every well-known participant port
    builtin.metatrafficUnicastLocatorList.push_back(peer);
    builtin.avoid_builtin_multicast = true;
    builtin.metatrafficMulticastLocatorList.clear();
    pqos.wire_protocol().default_unicast_locator_list.push_back(peer);
    pqos.wire_protocol().participant_id = -1;

    auto* factory = DomainParticipantFactory::get_instance();
    DomainParticipant* participant = factory->create_participant(domain, pqos);
    if (participant == nullptr) {
        std::cerr << "fastdds-probe: cannot create the participant\n";
        return 1;
    }
    TypeSupport string_type(new RosType<std::string>("std_msgs::msg::dds_::String_"));
    TypeSupport bool_type(new RosType<bool>("std_msgs::msg::dds_::Bool_"));
    TypeSupport diag_type(new RosType<DiagnosticArray>("diagnostic_msgs::msg::dds_::DiagnosticArray_"));
    string_type.register_type(participant);
    bool_type.register_type(participant);
    diag_type.register_type(participant);

    Subscriber* subscriber = participant->create_subscriber(SUBSCRIBER_QOS_DEFAULT);
    Publisher* publisher = participant->create_publisher(PUBLISHER_QOS_DEFAULT);
    std::vector<std::unique_ptr<DataReaderListener>> listeners;
    for (const auto& name : split(listen, ',')) {
        bool is_diag = name == "diagnostics";
        Topic* topic = participant->create_topic(dds_topic(ns, name),
                                                 is_diag ? diag_type.get_type_name() : string_type.get_type_name(),
                                                 TOPIC_QOS_DEFAULT);
        // ROS 2's default profile: reliable, volatile, keep last 10; state is transient local
        DataReaderQos rqos = DATAREADER_QOS_DEFAULT;
        rqos.reliability().kind = RELIABLE_RELIABILITY_QOS;
        rqos.durability().kind = name == "state" ? TRANSIENT_LOCAL_DURABILITY_QOS : VOLATILE_DURABILITY_QOS;
        rqos.history().kind = KEEP_LAST_HISTORY_QOS;
        rqos.history().depth = name == "state" ? 1 : 10;
        if (is_diag) {
            listeners.emplace_back(new PrintingListener<DiagnosticArray>(name, name == until));
        } else {
            listeners.emplace_back(new PrintingListener<std::string>(name, name == until));
        }
        if (subscriber->create_datareader(topic, rqos, listeners.back().get()) == nullptr) {
            std::cerr << "fastdds-probe: cannot create the reader for " << name << "\n";
            return 1;
        }
    }
    Topic* estop_topic = participant->create_topic(dds_topic(ns, "estop"), bool_type.get_type_name(), TOPIC_QOS_DEFAULT);
    DataWriterQos wqos = DATAWRITER_QOS_DEFAULT;
    wqos.reliability().kind = RELIABLE_RELIABILITY_QOS;
    wqos.durability().kind = VOLATILE_DURABILITY_QOS;
    wqos.history().kind = KEEP_LAST_HISTORY_QOS;
    wqos.history().depth = 10;
    MatchListener estop_match("estop");
    DataWriter* estop_writer = publisher->create_datawriter(estop_topic, wqos, &estop_match);
    if (estop_writer == nullptr) {
        std::cerr << "fastdds-probe: cannot create the estop writer\n";
        return 1;
    }
    emit("{\"event\":\"ready\",\"domain\":" + std::to_string(domain) + ",\"namespace\":" + json_string(ns) + "}");

    std::atomic<bool> quit{false};
    std::thread input([&]() {
        std::string line;
        while (!quit && std::getline(std::cin, line)) {
            if (line == "estop") {
                bool value = true;
                double t = monotonic_s();
                bool ok = estop_writer->write(&value);
                emit("{\"event\":\"sent\",\"topic\":\"estop\",\"data\":true,\"ok\":" +
                     std::string(ok ? "true" : "false") + ",\"t\":" + std::to_string(t) + "}");
            } else if (line == "quit") {
                quit = true;
            }
        }
        // end of input alone does not end the probe: --seconds or --until does
    });
    input.detach();  // a blocked getline must not keep the process alive

    auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (!quit && !until_seen && std::chrono::steady_clock::now() < deadline) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    quit = true;
    participant->delete_contained_entities();
    factory->delete_participant(participant);
    emit(std::string("{\"event\":\"end\",\"reason\":") +
         (until_seen ? "\"until\"" : std::chrono::steady_clock::now() >= deadline ? "\"timeout\"" : "\"quit\"") + "}");
    std::_Exit(0);  // the detached stdin thread may still be blocked in getline
}

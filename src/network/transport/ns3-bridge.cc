// The ns-3 bridge of rendezvous's `ns3` transport (docs/reference/ns3.md).
//
// One process serves one worker: it reads commands on stdin, one per line,
// and answers `reset` and `run` on stdout. Every run is a fresh ns-3
// simulation of 802.11 ad hoc nodes (the agents, then the central unit)
// that exchange frames through packet sockets (no IP stack: one-hop
// traffic needs none). Times are integer nanoseconds.
//
//   reset <nodes> <seed> <run> <standard> <mode> <tx_dbm> <loss> <a> <b>
//         <size> <queue_ns>                        -> "ok" | "error <why>"
//   move <t> <node> <x> <y> <z> <vx> <vy> <vz>     (at t: position, velocity;
//                                                   each an f64's bits in hex)
//   send <t> <id> <from> <to>                      (to = -1: broadcast)
//   run <until> <stop>                             -> "recv <id> <node> <t>"*
//                                                     then "done <now>"
//
// <size> is the frame body after the LLC/SNAP header (bytes, >= 4).
//
// `run` processes the simulation's events before `until`; with stop = 1 it
// stops early, after the first event in which a packet is received. Commands carry
// times at or after the simulation's clock; `move` and `send` are
// scheduled at their own time.

#include "ns3/core-module.h"
#include "ns3/mobility-module.h"
#include "ns3/network-module.h"
#include "ns3/wifi-module.h"

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

using namespace ns3;

namespace
{

// An EtherType of the IEEE's range for local experiments.
const uint16_t PROTOCOL = 0x88B5;

struct World
{
    std::vector<Ptr<Socket>> sockets;
    std::vector<Ptr<ConstantVelocityMobilityModel>> mobility;
    std::vector<Mac48Address> addresses;
    std::vector<uint32_t> devices;
    uint32_t size = 64;
    EventId stop;
    bool stopOnReceive = true;
    std::string received;
};

World world;

void
Receive(uint32_t node, Ptr<Socket> socket)
{
    Ptr<Packet> p;
    Address from;
    while ((p = socket->RecvFrom(from)))
    {
        if (p->GetSize() < 4)
        {
            continue;
        }
        uint8_t head[4];
        p->CopyData(head, 4);
        uint32_t id = uint32_t(head[0]) | uint32_t(head[1]) << 8 | uint32_t(head[2]) << 16 |
                      uint32_t(head[3]) << 24;
        world.received += "recv " + std::to_string(id) + " " + std::to_string(node) + " " +
                          std::to_string(Simulator::Now().GetNanoSeconds()) + "\n";
        if (world.stopOnReceive)
        {
            Simulator::Stop();
        }
    }
}

void
Send(uint32_t id, uint32_t from, int64_t to)
{
    std::vector<uint8_t> payload(world.size, 0);
    for (int b = 0; b < 4; ++b)
    {
        payload[b] = uint8_t(id >> (8 * b));
    }
    Ptr<Packet> p = Create<Packet>(payload.data(), world.size);
    PacketSocketAddress dest;
    dest.SetSingleDevice(world.devices.at(from));
    dest.SetPhysicalAddress(to < 0 ? Mac48Address::GetBroadcast() : world.addresses.at(to));
    dest.SetProtocol(PROTOCOL);
    world.sockets.at(from)->SendTo(p, 0, dest);
}

void
Move(uint32_t node, Vector position, Vector velocity)
{
    world.mobility.at(node)->SetPosition(position);
    world.mobility.at(node)->SetVelocity(velocity);
}

void
StopHere()
{
    Simulator::Stop();
}

Time
At(int64_t t)
{
    int64_t now = Simulator::Now().GetNanoSeconds();
    return NanoSeconds(t > now ? t - now : 0);
}

// The (standard, data mode) pair, or an error.
bool
Standard(const std::string& name, WifiStandard& standard)
{
    if (name == "802.11a")
        standard = WIFI_STANDARD_80211a;
    else if (name == "802.11g")
        standard = WIFI_STANDARD_80211g;
    else if (name == "802.11p")
        standard = WIFI_STANDARD_80211p;
    else
        return false;
    return true;
}

std::string
Reset(std::istringstream& in)
{
    uint32_t nodes;
    uint32_t seed;
    uint64_t run;
    std::string standardName;
    std::string mode;
    double txDbm;
    std::string loss;
    double a;
    double b;
    uint32_t size;
    int64_t queueNs;
    if (!(in >> nodes >> seed >> run >> standardName >> mode >> txDbm >> loss >> a >> b >> size >>
          queueNs))
    {
        return "error malformed reset";
    }
    WifiStandard standard;
    if (!Standard(standardName, standard))
    {
        return "error unknown standard " + standardName;
    }
    Simulator::Destroy();
    Mac48Address::ResetAllocationIndex();
    world = World();
    world.size = size < 4 ? 4 : size;
    RngSeedManager::SetSeed(seed == 0 ? 1 : seed);
    RngSeedManager::SetRun(run);

    Config::SetDefault("ns3::WifiMacQueue::MaxDelay", TimeValue(NanoSeconds(queueNs)));
    NodeContainer c;
    c.Create(nodes);

    YansWifiChannelHelper channel;
    channel.SetPropagationDelay("ns3::ConstantSpeedPropagationDelayModel");
    if (loss == "log-distance")
    {
        channel.AddPropagationLoss("ns3::LogDistancePropagationLossModel",
                                   "Exponent",
                                   DoubleValue(a),
                                   "ReferenceLoss",
                                   DoubleValue(b));
    }
    else if (loss == "friis")
    {
        channel.AddPropagationLoss("ns3::FriisPropagationLossModel");
    }
    else if (loss == "range")
    {
        channel.AddPropagationLoss("ns3::RangePropagationLossModel", "MaxRange", DoubleValue(a));
    }
    else
    {
        return "error unknown propagation " + loss;
    }
    YansWifiPhyHelper phy;
    Ptr<YansWifiChannel> ch = channel.Create();
    phy.SetChannel(ch);
    phy.Set("TxPowerStart", DoubleValue(txDbm));
    phy.Set("TxPowerEnd", DoubleValue(txDbm));

    WifiHelper wifi;
    wifi.SetStandard(standard);
    wifi.SetRemoteStationManager("ns3::ConstantRateWifiManager",
                                 "DataMode",
                                 StringValue(mode),
                                 "ControlMode",
                                 StringValue(mode),
                                 "NonUnicastMode",
                                 StringValue(mode));
    WifiMacHelper mac;
    mac.SetType("ns3::AdhocWifiMac");
    NetDeviceContainer devices = wifi.Install(phy, mac, c);

    MobilityHelper mobility;
    mobility.SetMobilityModel("ns3::ConstantVelocityMobilityModel");
    mobility.Install(c);

    PacketSocketHelper packetSockets;
    packetSockets.Install(c);

    // Every random variable of the run on a stream of its own number, so
    // that a run depends on its seed and run number only, whatever the
    // process simulated before it.
    int64_t stream = 0;
    stream += wifi.AssignStreams(devices, stream);
    stream += channel.AssignStreams(ch, stream);

    for (uint32_t i = 0; i < nodes; ++i)
    {
        world.mobility.push_back(c.Get(i)->GetObject<ConstantVelocityMobilityModel>());
        Ptr<NetDevice> device = devices.Get(i);
        world.addresses.push_back(Mac48Address::ConvertFrom(device->GetAddress()));
        world.devices.push_back(device->GetIfIndex());
        Ptr<Socket> s = Socket::CreateSocket(c.Get(i), PacketSocketFactory::GetTypeId());
        PacketSocketAddress local;
        local.SetSingleDevice(device->GetIfIndex());
        local.SetProtocol(PROTOCOL);
        s->Bind(local);
        s->SetRecvCallback(MakeBoundCallback(&Receive, i));
        world.sockets.push_back(s);
    }
    return "ok";
}

} // namespace

int
main(int argc, char** argv)
{
    std::ios::sync_with_stdio(false);
    std::string line;
    while (std::getline(std::cin, line))
    {
        if (line.compare(0, 5, "move ") == 0)
        {
            // The hot command: read without a stream.
            const char* p = line.c_str() + 4;
            char* end;
            int64_t t = std::strtoll(p, &end, 10);
            uint64_t node = std::strtoull(end, &end, 10);
            double v[6];
            for (double& x : v)
            {
                uint64_t bits = std::strtoull(end, &end, 16);
                std::memcpy(&x, &bits, sizeof x);
            }
            if (node < world.mobility.size())
            {
                Simulator::Schedule(At(t),
                                    &Move,
                                    uint32_t(node),
                                    Vector(v[0], v[1], v[2]),
                                    Vector(v[3], v[4], v[5]));
            }
            continue;
        }
        std::istringstream in(line);
        std::string cmd;
        in >> cmd;
        if (cmd == "reset")
        {
            std::cout << Reset(in) << "\n" << std::flush;
        }
        else if (cmd == "send")
        {
            int64_t t;
            uint32_t id;
            uint32_t from;
            int64_t to;
            if (in >> t >> id >> from >> to && from < world.sockets.size() &&
                to < int64_t(world.sockets.size()))
            {
                Simulator::Schedule(At(t), &Send, id, from, to);
            }
        }
        else if (cmd == "run")
        {
            int64_t until;
            int stopOnReceive;
            if (in >> until >> stopOnReceive)
            {
                world.stopOnReceive = stopOnReceive != 0;
                int64_t now = Simulator::Now().GetNanoSeconds();
                if (until - 1 > now)
                {
                    // Stops after the events of until − 1 ns scheduled so
                    // far: the events at until wait for the next run.
                    Simulator::Cancel(world.stop);
                    world.stop = Simulator::Schedule(NanoSeconds(until - 1 - now), &StopHere);
                    Simulator::Run();
                }
            }
            std::cout << world.received << "done " << Simulator::Now().GetNanoSeconds() << "\n"
                      << std::flush;
            world.received.clear();
        }
        else if (!cmd.empty())
        {
            std::cout << "error unknown command " << cmd << "\n" << std::flush;
        }
    }
    Simulator::Destroy();
    return 0;
}

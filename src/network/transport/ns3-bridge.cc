// The ns-3 bridge of rendezvous's `ns3` transport (docs/reference/ns3.md).
//
// One process serves one worker: it reads commands on stdin, one per line,
// and answers `reset` and `run` on stdout. Every run is a fresh ns-3
// simulation of 802.11 ad hoc nodes (the agents, then the central unit)
// that exchange UDP packets on port 9. Times are integer nanoseconds.
//
//   reset <nodes> <seed> <run> <standard> <mode> <tx_dbm> <loss> <a> <b>
//         <size> <queue_ns>                        -> "ok" | "error <why>"
//   move <t> <node> <x> <y> <z> <vx> <vy> <vz>     (at t: position, velocity)
//   send <t> <id> <from> <to>                      (to = -1: broadcast)
//   run <until> <stop>                             -> "recv <id> <node> <t>"*
//                                                     then "done <now>"
//
// `run` processes the simulation's events before `until`; with stop = 1 it
// stops early, after the first event in which a packet is received. Commands carry
// times at or after the simulation's clock; `move` and `send` are
// scheduled at their own time.

#include "ns3/core-module.h"
#include "ns3/internet-module.h"
#include "ns3/mobility-module.h"
#include "ns3/network-module.h"
#include "ns3/wifi-module.h"

#include <cstdint>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

using namespace ns3;

namespace
{

const uint16_t PORT = 9;

struct World
{
    std::vector<Ptr<Socket>> sockets;
    std::vector<Ptr<ConstantVelocityMobilityModel>> mobility;
    std::vector<Ipv4Address> addresses;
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
    Ipv4Address dest = to < 0 ? Ipv4Address("255.255.255.255") : world.addresses.at(to);
    world.sockets.at(from)->SendTo(p, 0, InetSocketAddress(dest, PORT));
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
    Ipv4AddressGenerator::Reset();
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

    InternetStackHelper internet;
    internet.Install(c);
    Ipv4AddressHelper ipv4;
    ipv4.SetBase("10.1.0.0", "255.255.0.0");
    Ipv4InterfaceContainer ifs = ipv4.Assign(devices);
    // Every node knows every other's MAC address: no ARP traffic.
    NeighborCacheHelper neighbours;
    neighbours.PopulateNeighborCache(ifs);

    // Every random variable of the run on a stream of its own number, so
    // that a run depends on its seed and run number only, whatever the
    // process simulated before it.
    int64_t stream = 0;
    stream += wifi.AssignStreams(devices, stream);
    stream += channel.AssignStreams(ch, stream);
    stream += internet.AssignStreams(c, stream);

    for (uint32_t i = 0; i < nodes; ++i)
    {
        world.mobility.push_back(c.Get(i)->GetObject<ConstantVelocityMobilityModel>());
        world.addresses.push_back(ifs.GetAddress(i));
        Ptr<Socket> s = Socket::CreateSocket(c.Get(i), UdpSocketFactory::GetTypeId());
        s->SetAllowBroadcast(true);
        s->Bind(InetSocketAddress(Ipv4Address::GetAny(), PORT));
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
        std::istringstream in(line);
        std::string cmd;
        in >> cmd;
        if (cmd == "reset")
        {
            std::cout << Reset(in) << "\n" << std::flush;
        }
        else if (cmd == "move")
        {
            int64_t t;
            uint32_t node;
            double x, y, z, vx, vy, vz;
            if (in >> t >> node >> x >> y >> z >> vx >> vy >> vz && node < world.mobility.size())
            {
                Simulator::Schedule(At(t), &Move, node, Vector(x, y, z), Vector(vx, vy, vz));
            }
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

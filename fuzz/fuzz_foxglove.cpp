// libFuzzer target: the Foxglove WebSocket server's client messages through the parser every
// session runs on a text frame (parseFoxgloveClientMessage, web/src/foxglove_server.cpp). Any
// bytes give one of the four outcomes without throwing; each problem is one non-empty status line;
// what was accepted survives being written as a message and parsed again. (The WebSocket frames
// themselves are parsed by Boost.Beast's websocket::stream, not by overstep.)
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string_view>

#include "overstep/web/foxglove_server.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace w = overstep::web;
  using Op = w::FoxgloveClientMessage::Op;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const w::FoxgloveClientMessage m = w::parseFoxgloveClientMessage(text);
  for (const auto& p : m.problems)
    if (p.empty() || p.size() > 200) std::abort();  // a status line, never the client's text in full
  switch (m.op) {
    case Op::Invalid:
    case Op::Unsupported:
      if (m.problems.size() != 1 || !m.subscriptions.empty() || !m.subscription_ids.empty()) std::abort();
      break;
    case Op::Subscribe: {
      if (!m.subscription_ids.empty()) std::abort();
      nlohmann::json subs = nlohmann::json::array();
      for (const auto& s : m.subscriptions) subs.push_back({{"id", s.id}, {"channelId", s.channel}});
      const auto again = w::parseFoxgloveClientMessage(nlohmann::json{{"op", "subscribe"}, {"subscriptions", subs}}.dump());
      if (again.op != Op::Subscribe || !again.problems.empty() || again.subscriptions.size() != m.subscriptions.size())
        std::abort();
      for (std::size_t i = 0; i < m.subscriptions.size(); ++i)
        if (again.subscriptions[i].id != m.subscriptions[i].id ||
            again.subscriptions[i].channel != m.subscriptions[i].channel)
          std::abort();
      break;
    }
    case Op::Unsubscribe: {
      if (!m.subscriptions.empty()) std::abort();
      const auto again = w::parseFoxgloveClientMessage(
          nlohmann::json{{"op", "unsubscribe"}, {"subscriptionIds", m.subscription_ids}}.dump());
      if (again.op != Op::Unsubscribe || !again.problems.empty() || again.subscription_ids != m.subscription_ids)
        std::abort();
      break;
    }
  }
  return 0;
}

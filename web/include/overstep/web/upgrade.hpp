#pragma once
// The hook through which HttpServer hands a WebSocket upgrade request over (the Foxglove stream of
// the dashboard). The HTTP session detects `Upgrade: websocket` before routing and gives the
// socket, the parsed request and any bytes it already read past the request to the handler; from
// then on the connection belongs to the handler (it no longer counts against max_connections).
// Both calls run on the HTTP server's thread.
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http/message.hpp>
#include <boost/beast/http/string_body.hpp>

namespace overstep::web {

class UpgradeHandler {
 public:
  virtual ~UpgradeHandler() = default;
  virtual void upgrade(boost::asio::ip::tcp::socket socket,
                       boost::beast::http::request<boost::beast::http::string_body> request,
                       boost::beast::flat_buffer leftover) = 0;
  /// HttpServer::stop(): close every upgraded connection so that the server thread can end.
  virtual void closeAll() = 0;
};

}  // namespace overstep::web

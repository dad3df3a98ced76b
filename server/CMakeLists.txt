# epivold: the render daemon. The only target with server sockets; the render thread links the
# renderer, everything else sees only the protocol.
add_executable(epivold
  main.cpp
  Config.cpp
  Outbox.cpp
  RenderPlan.cpp
  RenderWorker.cpp
  OutputStage.cpp
  ReplyChannel.cpp
  RequestLog.cpp
  RequestQueue.cpp
  SceneFraming.cpp
  SceneRegistry.cpp
  SceneSource.cpp
  SendWindow.cpp
  Server.cpp
  ZapHandler.cpp)
target_compile_definitions(epivold PRIVATE EPIVOL_VERSION="${PROJECT_VERSION}")
target_link_libraries(epivold PRIVATE epivol_protocol epivol_renderer epivol_scene epivol_core
                      PkgConfig::ZMQ spdlog::spdlog CLI11::CLI11 Threads::Threads)

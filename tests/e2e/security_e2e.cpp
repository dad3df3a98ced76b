// CURVE: keygen makes usable keys, an allowed client key is served, an unknown key, a plain
// client and a wrong server key are refused with messages that say which, and key files are
// checked before the daemon starts.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include "DaemonFixture.h"
#include "epivol/protocol/CurveKeys.h"

namespace epivol::e2e {
namespace {

struct KeyFiles {
  fs::path key, pub;
  protocol::CurveKeyPair pair;
};

KeyFiles keygen(const fs::path& dir, const std::string& name) {
  const fs::path prefix = dir / name;
  const CommandResult result =
      runCommand({(binDir() / "epivol-client").string(), "keygen", "--out", prefix.string()});
  if (result.exitCode != 0) throw std::runtime_error("keygen failed: " + result.output);
  KeyFiles files{prefix.string() + ".key", prefix.string() + ".pub", {}};
  files.pair = protocol::parseKeyPairFile(readText(files.key), files.key.string());
  return files;
}

class Curve : public ::testing::Test {
 protected:
  Curve() {
    writeText(allowFile, "# the test client\n" + readText(client.pub));
    clientKeys = {server.pair.publicKey, client.pair.publicKey, client.pair.secretKey};
    daemon.emplace(Daemon::Options{
        .args = {"--curve-secret", server.key.string(), "--allow", allowFile.string()},
        .keys = &clientKeys});
  }

  CommandResult runClient(std::vector<std::string> args) {
    args.insert(args.begin(), {"--timeout", "1", "--retries", "0"});
    return daemon->client(args);
  }

  TempDir keys;
  KeyFiles server = keygen(keys.path(), "server");
  KeyFiles client = keygen(keys.path(), "client");
  KeyFiles stranger = keygen(keys.path(), "stranger");
  fs::path allowFile = keys.path() / "allowed";
  ClientKeys clientKeys;
  std::optional<Daemon> daemon;
};

TEST(Keygen, WritesAPrivateKeyPairAndItsPublicKey) {
  TempDir dir;
  const KeyFiles files = keygen(dir.path(), "me");
  EXPECT_TRUE(protocol::isZ85Key(files.pair.publicKey));
  EXPECT_TRUE(protocol::isZ85Key(files.pair.secretKey));
  EXPECT_NE(files.pair.publicKey, files.pair.secretKey);
  EXPECT_EQ(protocol::parseKeyList(readText(files.pub), "me.pub"),
            std::vector<std::string>{files.pair.publicKey});
  struct stat info {};
  ASSERT_EQ(stat(files.key.c_str(), &info), 0);
  EXPECT_EQ(info.st_mode & 0777, 0600u);  // the secret is nobody else's to read

  const std::string client = (binDir() / "epivol-client").string();
  const std::string prefix = (dir.path() / "me").string();
  const CommandResult again = runCommand({client, "keygen", "--out", prefix});
  EXPECT_NE(again.exitCode, 0);
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
  EXPECT_EQ(readText(files.key), protocol::formatKeyPairFile(files.pair));
  EXPECT_EQ(runCommand({client, "keygen", "--out", prefix, "--force"}).exitCode, 0);
  EXPECT_NE(readText(files.key), protocol::formatKeyPairFile(files.pair));
}

TEST(Keygen, KeyFilesAreParsedStrictly) {
  const std::string key(40, 'a');
  EXPECT_EQ(protocol::parseKeyList("# c\n\n  " + key + "  \n" + key + "\n", "f").size(), 2u);
  EXPECT_THROW(protocol::parseKeyList(key + " # a comment\n", "f"), std::invalid_argument);
  EXPECT_THROW(protocol::parseKeyList(std::string(39, 'a') + "\n", "f"), std::invalid_argument);
  EXPECT_THROW(protocol::parseKeyList(std::string(39, 'a') + "~\n", "f"), std::invalid_argument);
  EXPECT_THROW(protocol::parseKeyPairFile("public-key = " + key + "\n", "f"),
               std::invalid_argument);
  EXPECT_THROW(protocol::parseKeyPairFile("public-key = " + key + "\npublic-key = " + key, "f"),
               std::invalid_argument);
  try {
    protocol::parseKeyPairFile("# ok\nwhat = " + key + "\n", "my.key");
    ADD_FAILURE() << "accepted an unknown entry";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("my.key:2: ", 0), 0u) << e.what();
  }
}

TEST_F(Curve, AnAllowedKeyIsServed) {
  Client raw(daemon->endpoint(), &clientKeys);
  EXPECT_NO_THROW(as<protocol::PongReply>(raw.call("p", protocol::PingRequest{})));
  // The client takes the server key as a .pub file or as the key itself.
  for (const std::string& serverKey : {server.pub.string(), server.pair.publicKey}) {
    const CommandResult ping =
        runClient({"--server-key", serverKey, "--client-key", client.key.string(), "ping"});
    EXPECT_EQ(ping.exitCode, 0) << ping.output;
  }
}

TEST_F(Curve, UnknownKeysPlainClientsAndWrongServerKeysAreRefused) {
  const CommandResult unknown = runClient(
      {"--server-key", server.pub.string(), "--client-key", stranger.key.string(), "ping"});
  EXPECT_EQ(unknown.exitCode, 2);
  EXPECT_NE(unknown.output.find("refused this client's CURVE key " + stranger.pair.publicKey),
            std::string::npos)
      << unknown.output;

  const CommandResult plain = runClient({"ping"});
  EXPECT_EQ(plain.exitCode, 2);
  EXPECT_NE(plain.output.find("give --server-key and --client-key"), std::string::npos)
      << plain.output;

  const CommandResult wrongServer = runClient(
      {"--server-key", stranger.pub.string(), "--client-key", client.key.string(), "ping"});
  EXPECT_EQ(wrongServer.exitCode, 2);
  EXPECT_NE(wrongServer.output.find("--server-key"), std::string::npos) << wrongServer.output;

  // Raw clients get nothing at all.
  const ClientKeys strangerKeys{server.pair.publicKey, stranger.pair.publicKey,
                                stranger.pair.secretKey};
  Client rawStranger(daemon->endpoint(), &strangerKeys);
  rawStranger.send("p", protocol::PingRequest{});
  EXPECT_FALSE(rawStranger.tryReceive(500ms));
  Client rawPlain(daemon->endpoint());
  rawPlain.send("p", protocol::PingRequest{});
  EXPECT_FALSE(rawPlain.tryReceive(500ms));

  EXPECT_NE(daemon->log().find("client key " + stranger.pair.publicKey + " is not in --allow"),
            std::string::npos)
      << daemon->log();
  // And the allowed client still is served.
  Client allowed(daemon->endpoint(), &clientKeys);
  EXPECT_NO_THROW(as<protocol::PongReply>(allowed.call("p", protocol::PingRequest{})));
}

TEST_F(Curve, BadKeyFilesStopTheDaemonAtStartup) {
  TempDir dir;
  writeText(dir.path() / "empty", "# nobody\n");
  // A .key whose public key belongs to another secret.
  writeText(dir.path() / "mixed.key",
            protocol::formatKeyPairFile({client.pair.publicKey, server.pair.secretKey}));
  // A good key pair that other users can read (before: accepted silently).
  fs::copy_file(server.key, dir.path() / "open.key");
  fs::permissions(dir.path() / "open.key", fs::perms::owner_read | fs::perms::owner_write |
                                               fs::perms::group_read | fs::perms::others_read);
  const std::string daemonBin = (binDir() / "epivold").string();
  const std::string bind = "ipc://" + (dir.path() / "s").string();
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--curve-secret", server.key.string(), "--allow", (dir.path() / "empty").string()},
       "lists no client key"},
      {{"--curve-secret", server.pub.string(), "--allow", allowFile.string()},
       "a bare key, as in a .pub file"},
      {{"--curve-secret", (dir.path() / "mixed.key").string(), "--allow", allowFile.string()},
       "does not belong"},
      {{"--curve-secret", server.key.string(), "--allow", server.key.string()},
       "expected a 40-character Z85 CURVE key"},
      {{"--curve-secret", server.key.string()}, "go together"},
      {{"--curve-secret", (dir.path() / "open.key").string(), "--allow", allowFile.string()},
       "readable by other users (mode 0644)"},
  };
  for (const auto& [args, mentions] : cases) {
    std::vector<std::string> argv = {daemonBin, "--bind", bind};
    argv.insert(argv.end(), args.begin(), args.end());
    const CommandResult result = runCommand(argv, 20s);
    EXPECT_EQ(result.exitCode, 2) << result.output;
    EXPECT_NE(result.output.find(mentions), std::string::npos) << result.output;
  }
}

}  // namespace
}  // namespace epivol::e2e

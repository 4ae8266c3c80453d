// The connection table (web/connections.hpp) on its own: who is dropped when a new
// connection arrives at the limit.
#include <gtest/gtest.h>

#include <thread>

#include "web/connections.hpp"

namespace {

using regait::web::Connections;
using State = Connections::State;

struct Table {
  std::shared_ptr<Connections> table = std::make_shared<Connections>();
  std::vector<std::unique_ptr<Connections::Slot>> slots;
  std::vector<int> dropped;  // indices into slots, in the order dropped

  // Admits one more; its close callback records it. -1 if refused.
  int admit(int max) {
    auto slot = table->admit(max);
    if (!slot) return -1;
    const int index = static_cast<int>(slots.size());
    slot->on_evict([this, index] { dropped.push_back(index); });
    slots.push_back(std::move(slot));
    return index;
  }
};

// Distinct "since" times: the table orders by the steady clock.
void tick() { std::this_thread::sleep_for(std::chrono::milliseconds(2)); }

TEST(Connections, BelowTheLimitNobodyIsDropped) {
  Table t;
  for (int i = 0; i < 5; ++i) EXPECT_EQ(t.admit(5), i);
  EXPECT_TRUE(t.dropped.empty());
  EXPECT_EQ(t.table->stats().open, 5u);
  EXPECT_EQ(t.table->stats().accepted, 5u);
}

TEST(Connections, AtTheLimitTheLongestWaitingIsDroppedAndClosingOnesGoFirst) {
  Table t;
  for (int i = 0; i < 4; ++i, tick()) t.admit(4);
  // 0 busy (never dropped), 1 waiting since long, 2 waiting since now, 3 closing
  t.slots[0]->set(State::busy);
  tick();
  t.slots[2]->set(State::waiting);
  t.slots[3]->set(State::closing);
  EXPECT_EQ(t.admit(4), 4);
  EXPECT_EQ(t.dropped, std::vector<int>({3})) << "a closing connection goes first";
  EXPECT_EQ(t.admit(4), 5);
  EXPECT_EQ(t.dropped, std::vector<int>({3, 1})) << "then the one waiting longest";
  EXPECT_EQ(t.table->stats().open, 4u) << "dropped ones no longer count";
  t.slots[3].reset();  // the dropped sessions end
  t.slots[1].reset();
  EXPECT_EQ(t.table->stats().open, 4u);
  EXPECT_EQ(t.table->stats().evicted, 2u);
}

TEST(Connections, WhenAllAreBusyTheNewcomerIsRefused) {
  Table t;
  for (int i = 0; i < 3; ++i) t.admit(3);
  for (auto& s : t.slots) s->set(State::busy);
  EXPECT_EQ(t.admit(3), -1);
  EXPECT_TRUE(t.dropped.empty());
  EXPECT_EQ(t.table->stats().refused, 1u);
  // one answered: back to waiting, so droppable
  t.slots[1]->set(State::waiting);
  EXPECT_EQ(t.admit(3), 3);
  EXPECT_EQ(t.dropped, std::vector<int>({1}));
}

TEST(Connections, EvictOneDropsWithoutAdmitting) {
  Table t;
  t.admit(10);
  tick();
  t.admit(10);
  EXPECT_TRUE(t.table->evict_one());
  EXPECT_EQ(t.dropped, std::vector<int>({0}));
  EXPECT_TRUE(t.table->evict_one());
  EXPECT_FALSE(t.table->evict_one()) << "each is dropped once";
  EXPECT_EQ(t.table->stats().open, 0u);
}

TEST(Connections, AGoneConnectionGivesItsPlaceBack) {
  Table t;
  t.admit(1);
  t.slots[0]->set(State::busy);
  EXPECT_EQ(t.admit(1), -1);
  t.slots[0].reset();
  EXPECT_EQ(t.table->stats().open, 0u);
  EXPECT_EQ(t.admit(1), 1);
}

}  // namespace

<?xml version="1.0"?>
<!--
  Messages of MAVLink's common.xml that PX4 sends but pymavlink's generated dialects leave out
  (they are marked work-in-progress upstream). Types and names as in common.xml; the codec parses
  this file with pymavlink's own generator parser (pymavlink.generator.mavparse), which computes
  the wire order and CRC_EXTRA, and adds the messages to the dialect it decodes with
  (offboard/mavlink/dialect.py). A real PX4 SITL sends all four (../shared/sitl recordings).
-->
<mavlink>
  <version>3</version>
  <messages>
    <message id="8" name="LINK_NODE_STATUS">
      <description>Status of one node in the communication chain.</description>
      <field type="uint64_t" name="timestamp" units="ms">Time since system boot.</field>
      <field type="uint8_t" name="tx_buf" units="%">Remaining free transmit buffer space.</field>
      <field type="uint8_t" name="rx_buf" units="%">Remaining free receive buffer space.</field>
      <field type="uint32_t" name="tx_rate" units="bytes/s">Transmit rate.</field>
      <field type="uint32_t" name="rx_rate" units="bytes/s">Receive rate.</field>
      <field type="uint16_t" name="rx_parse_err" units="bytes">Bytes that could not be parsed.</field>
      <field type="uint16_t" name="tx_overflows" units="bytes">Transmit buffer overflows.</field>
      <field type="uint16_t" name="rx_overflows" units="bytes">Receive buffer overflows.</field>
      <field type="uint32_t" name="messages_sent">Messages sent.</field>
      <field type="uint32_t" name="messages_received">Messages received.</field>
      <field type="uint32_t" name="messages_lost">Messages lost.</field>
    </message>
    <message id="380" name="TIME_ESTIMATE_TO_TARGET">
      <description>Time estimates for events and actions from the current state.</description>
      <field type="int32_t" name="safe_return" units="s">Time to complete the safe-return action; -1: none.</field>
      <field type="int32_t" name="land" units="s">Time to complete LAND; -1: none.</field>
      <field type="int32_t" name="mission_next_item" units="s">Time to the current mission item; -1: none.</field>
      <field type="int32_t" name="mission_end" units="s">Time to the end of the mission; -1: none.</field>
      <field type="int32_t" name="commanded_action" units="s">Time to complete the commanded action; -1: none.</field>
    </message>
    <message id="410" name="EVENT">
      <description>An event of the events interface.</description>
      <field type="uint8_t" name="destination_component">Component ID.</field>
      <field type="uint8_t" name="destination_system">System ID.</field>
      <field type="uint32_t" name="id">Event ID.</field>
      <field type="uint32_t" name="event_time_boot_ms" units="ms">Time since system boot of the event.</field>
      <field type="uint16_t" name="sequence">Sequence number.</field>
      <field type="uint8_t" name="log_levels">Log levels.</field>
      <field type="uint8_t[40]" name="arguments">Arguments.</field>
    </message>
    <message id="411" name="CURRENT_EVENT_SEQUENCE">
      <description>The newest event sequence number of a component.</description>
      <field type="uint16_t" name="sequence">Sequence number.</field>
      <field type="uint8_t" name="flags">Flag bitset.</field>
    </message>
  </messages>
</mavlink>

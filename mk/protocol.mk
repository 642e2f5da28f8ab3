# mk/protocol.mk: the protocol's document and its bus load, from the DBC.
#   make protocol-doc   rewrite dbc/PROTOCOL.md from dbc/arm.dbc (check it in;
#                       tests/protocol/test_protocol_doc.py fails while it is stale)
#   make busload        computed worst-case bus load of the DBC's cyclic messages,
#                       failing above the 40 % budget
.PHONY: protocol-doc busload

# Always regenerated (it takes a moment): a checkout's file times say nothing
# about whether the checked-in document matches the DBC.
protocol-doc: $(STAMP)
	$(BIN)/python scripts/dbc_to_md.py dbc/arm.dbc -o dbc/PROTOCOL.md

busload: $(STAMP)
	$(BIN)/armctl busload --exact --max-percent 40
